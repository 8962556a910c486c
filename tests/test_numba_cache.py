"""A compiled module's numba cache is dropped when any file its code comes from changes."""

from ema_env.numba_cache import drop_stale_cache, kernel_sources


def test_cache_is_dropped_when_a_source_changes_and_kept_otherwise(tmp_path):
    module = tmp_path / "engine.py"
    dependency = tmp_path / "physics.py"
    module.write_text("x = 1\n")
    dependency.write_text("k = 2.0\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    compiled = [cache / "engine._step-1.py311.nbi", cache / "engine._step-1.py311.1.nbc"]
    other = cache / "physics.law-3.py311.nbi"
    for f in [*compiled, other]:
        f.write_text("cached")
    drop_stale_cache(module, [dependency])            # no stamp yet: stale
    assert not any(f.exists() for f in compiled) and other.exists()
    for f in compiled:
        f.write_text("cached")
    drop_stale_cache(module, [dependency])            # same sources: kept
    assert all(f.exists() for f in compiled)
    dependency.write_text("k = 3.0\n")
    drop_stale_cache(module, [dependency])            # a dependency changed: dropped
    assert not any(f.exists() for f in compiled)


def test_kernel_sources_cover_the_kernel_the_physics_and_the_parameter_layout():
    names = {(p.parent.name, p.name) for p in kernel_sources()}
    assert {("kernel", "integrator.py"), ("kernel", "pipeline.py"), ("physics", "friction.py"),
            ("ema_env", "params.py")} <= names
