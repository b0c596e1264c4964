"""Linters as tests: pyflakes-class errors (undefined names, unused imports) fail the suite."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_finds_no_errors():
    done = subprocess.run([sys.executable, '-m', 'ruff', 'check', '--select', 'F,E9', '--line-length', '120',
                           str(ROOT / 'lttconvoy_ros'), str(ROOT / 'test')], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
