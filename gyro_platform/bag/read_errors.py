"""The error every bag reader raises: its ``str`` is one line."""


class BagReadError(ValueError):
    """The input is missing, not a bag, corrupt or truncated; ``str`` is one line."""


def channel_redeclared(file: str, cid: int, known: str, topic: str) -> BagReadError:
    """
    Return the error of a channel id declared for two topics.

    Not one ``bag repair`` can mend: which of the messages on that id belong to which topic is
    not in the file, so the message does not send the user there.
    """
    return BagReadError(f'{file}: channel {cid} is declared twice, as {known} and as {topic}: '
                        'which messages belong to which topic is not in the file (no repair '
                        'can tell); export the bag again from its source')
