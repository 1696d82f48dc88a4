"""`import talkinghead.nn` loads numpy and the standard library only (checked in a fresh interpreter)."""

import json
import subprocess
import sys

import pytest

FORBIDDEN = ("scipy", "cv2", "imageio", "tqdm", "torch", "threadpoolctl", "matplotlib")

CODE = """
import json, sys
import {module}
top = sorted({{m.split('.')[0] for m in sys.modules}})
print(json.dumps([m for m in top if m not in sys.stdlib_module_names]))
"""


@pytest.mark.parametrize("module", ["talkinghead.nn", "talkinghead.nn.reference", "talkinghead.nn.network"])
def test_import_loads_numpy_and_stdlib_only(module):
    out = subprocess.run([sys.executable, "-c", CODE.format(module=module)], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    third_party = json.loads(out.splitlines()[-1])
    assert not set(third_party) & set(FORBIDDEN), third_party
    # anything else must be numpy, the package itself, or the import machinery (_distutils_hack,
    # the editable-install finder)
    assert all(m in ("numpy", "talkinghead") or m.startswith("_") for m in third_party), third_party
