"""numba's cache is dropped whole when any source of the package changes (jit.py)."""
import os

from gyro_platform.jit import purge_stale_cache, sources_fingerprint


def _package(root):
    pkg = root / 'pkg'
    (pkg / 'kernel' / '__pycache__').mkdir(parents=True)
    (pkg / 'kernel' / 'step.py').write_text('@jit\ndef x():\n    return 1\n')
    (pkg / 'kernel' / 'batch.py').write_text('@jit\ndef y():\n    return x()\n')
    (pkg / 'bag_report.py').write_text('z = 3\n')
    return pkg


def test_a_changed_source_in_another_file_drops_every_cached_kernel(tmp_path):
    pkg = _package(tmp_path)
    stamp = str(pkg / 'kernel' / '__pycache__' / 'kernel_sources.sha256')
    assert purge_stale_cache(str(pkg), stamp)            # no fingerprint yet: purge
    cached = pkg / 'kernel' / '__pycache__' / 'batch.run-1.py311.nbi'
    cached.write_bytes(b'old machine code')
    assert not purge_stale_cache(str(pkg), stamp)        # nothing changed: kept
    assert cached.exists()
    (pkg / 'bag_report.py').write_text('z = 4\n')            # no kernel in it: kept
    assert not purge_stale_cache(str(pkg), stamp)
    (pkg / 'kernel' / 'step.py').write_text('@jit\ndef x():\n    return 3\n')  # batch.py not
    assert purge_stale_cache(str(pkg), stamp)
    assert not cached.exists()
    with open(stamp) as f:
        assert f.read().strip() == sources_fingerprint(str(pkg))


def test_the_installed_package_has_its_fingerprint():
    import gyro_platform.jit as jit
    assert jit.HAVE_NUMBA, 'requirements.txt pins numba'
    with open(jit._FINGERPRINT) as f:
        assert f.read().strip() == sources_fingerprint()
    assert os.path.isdir(os.path.dirname(jit._FINGERPRINT))
