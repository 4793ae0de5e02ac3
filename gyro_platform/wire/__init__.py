"""The message interface: topics, types, CDR layouts and what a decoded message means."""
