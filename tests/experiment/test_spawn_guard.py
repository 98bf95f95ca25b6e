"""A script that starts worker processes without the spawn guard gets a clear error."""

from __future__ import annotations

import subprocess
import sys

import pytest

from swarmevo.errors import UsageError
from swarmevo.experiment import local
from swarmevo.experiment.local import _has_main_guard


def test_the_guard_is_found_at_the_top_level_only():
    assert _has_main_guard('if __name__ == "__main__":\n    main()\n')
    assert _has_main_guard("if '__main__' == __name__:\n    main()\n")
    assert not _has_main_guard("main()\n")
    assert not _has_main_guard('def f():\n    if __name__ == "__main__":\n        main()\nf()\n')


@pytest.mark.parametrize(("guarded", "ok"), [(True, True), (False, False)])
def test_a_script_without_the_guard_is_told_so(tmp_path, guarded, ok):
    body = ("from swarmevo.experiment.local import check_spawn_guard\n"
            + ('if __name__ == "__main__":\n    check_spawn_guard()\n    print("started")\n'
               if guarded else 'check_spawn_guard()\nprint("started")\n'))
    script = tmp_path / "my_run.py"
    script.write_text(body)
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                            timeout=120)
    assert (result.returncode == 0) == ok
    if not ok:
        last = result.stderr.strip().splitlines()[-1]
        assert "UsageError: my_run.py has no `if __name__ == \"__main__\":`" in last
        assert "workers=1" in last


def test_the_pool_checks_before_it_starts_a_process(monkeypatch):
    def refuse():
        raise UsageError("no guard")

    monkeypatch.setattr(local, "check_spawn_guard", refuse)
    with pytest.raises(UsageError, match="no guard"):
        local.execute_pool([{"batch": None}], 2, None, None, None)
