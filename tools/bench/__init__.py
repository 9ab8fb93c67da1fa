"""Benchmark suites for `liquidlab bench`: each module has run(out_dir, quick) -> dict."""
