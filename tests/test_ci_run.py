""".ci/run's Debian tools step: CI has mbpoll (and chromium with its driver), or it fails
before doing anything else.

The script runs for real, with a PATH that holds only the tools it uses and fakes of
``apt-get``, ``apt-cache`` and ``python3``. The fake ``python3`` (the first command after
the tools step, which creates the virtualenv) records ``PLC_REQUIRE_MBPOLL`` and
``PLC_REQUIRE_CHROMIUM`` and stops the script, so nothing is installed and no test suite runs.
The mbpoll tests put fakes of chromium and chromedriver on the PATH; the chromium test
leaves them out.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

CI_RUN = Path(__file__).resolve().parents[1] / ".ci" / "run"
TOOLS = ("bash", "dirname", "date", "id", "mktemp")


def fake(bin_dir: Path, name: str, body: str) -> None:
    path = bin_dir / name
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(0o755)


# what the fake python3 logs when CI goes on with every tool required
GO = "python3 PLC_REQUIRE_MBPOLL=1 PLC_REQUIRE_CHROMIUM=1 PLC_REQUIRE_MOSQUITTO=1"


def ci_bin(
    tmp_path: Path, *, apt: str | None, known: bool, mbpoll: bool = False, mosquitto: bool = True,
    chromium: bool = True,
) -> Path:
    """A PATH directory: the real tools, a fake python3, optionally mbpoll and apt.

    ``apt``: None for no apt-get; "installs" (creates the package's command), "fails" (exit 100), or
    "noop" (exit 0 without installing anything). ``known``: whether apt-cache knows mbpoll.
    """
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for tool in TOOLS:
        real = shutil.which(tool)
        assert real, f"{tool} is needed to run .ci/run"
        (bin_dir / tool).symlink_to(real)
    log = tmp_path / "log"
    fake(bin_dir, "python3", f'echo "python3 PLC_REQUIRE_MBPOLL=$PLC_REQUIRE_MBPOLL'
         f' PLC_REQUIRE_CHROMIUM=$PLC_REQUIRE_CHROMIUM'
         f' PLC_REQUIRE_MOSQUITTO=$PLC_REQUIRE_MOSQUITTO" >> {log}\n'
         "exit 3\n")
    fake(bin_dir, "sudo", 'exec "$@"\n')
    if mbpoll:
        fake(bin_dir, "mbpoll", "exit 0\n")
    if mosquitto:
        fake(bin_dir, "mosquitto", "exit 0\n")
    if chromium:
        fake(bin_dir, "chromium", "exit 0\n")
        fake(bin_dir, "chromedriver", "exit 0\n")
    if apt is not None:
        fake(bin_dir, "apt-cache", f"exit {0 if known else 100}\n")
        # the fake install makes the command of the package it is given
        install = {
            # creates the program of the package named last (chromium-driver's is chromedriver)
            "installs": 'for p; do :; done\n'
            'c=$p; [ "$p" = chromium-driver ] && c=chromedriver\n'
            f"printf '#!/bin/sh\\nexit 0\\n' > {bin_dir}/$c\n"
            f"/bin/chmod 755 {bin_dir}/$c\nexit 0\n",
            "fails": "exit 100\n",
            "noop": "exit 0\n",
        }[apt]
        fake(bin_dir, "apt-get", f'echo "apt-get $1" >> {log}\n'
             f'if [ "$1" = install ]; then\n{install}fi\nexit 0\n')
    return bin_dir


def run_ci(tmp_path: Path, bin_dir: Path) -> tuple[int, str, list[str]]:
    env = {"PATH": str(bin_dir), "HOME": str(tmp_path), "TMPDIR": str(tmp_path)}
    proc = subprocess.run(
        [str(bin_dir / "bash"), str(CI_RUN)], env=env, capture_output=True, text=True, timeout=60
    )
    log = tmp_path / "log"
    lines = log.read_text().splitlines() if log.exists() else []
    return proc.returncode, proc.stderr, lines


@pytest.mark.parametrize("apt", ["fails", "noop"])
def test_ci_fails_loudly_when_mbpoll_cannot_be_installed(tmp_path: Path, apt: str) -> None:
    rc, err, log = run_ci(tmp_path, ci_bin(tmp_path, apt=apt, known=True))
    assert rc == 1
    assert "CI:" in err and "mbpoll" in err
    assert not any(line.startswith("python3") for line in log), "CI went on without mbpoll"


def test_ci_fails_loudly_without_mbpoll_and_apt(tmp_path: Path) -> None:
    rc, err, log = run_ci(tmp_path, ci_bin(tmp_path, apt=None, known=False))
    assert rc == 1 and "mbpoll" in err and "apt-get" in err
    assert log == []


def test_ci_updates_the_package_lists_when_apt_does_not_know_mbpoll(tmp_path: Path) -> None:
    rc, _err, log = run_ci(tmp_path, ci_bin(tmp_path, apt="installs", known=False))
    assert log == ["apt-get update", "apt-get install", GO]
    assert rc == 3  # the fake python3 stopped it


def test_ci_retries_after_an_update_when_the_install_fails(tmp_path: Path) -> None:
    rc, err, log = run_ci(tmp_path, ci_bin(tmp_path, apt="fails", known=True))
    assert log == ["apt-get install", "apt-get update", "apt-get install"]
    assert rc == 1 and "could not install mbpoll" in err


@pytest.mark.parametrize("how", ["already there", "installed by CI"])
def test_ci_requires_mbpoll_for_the_tests(tmp_path: Path, how: str) -> None:
    bin_dir = ci_bin(tmp_path, apt="installs", known=True, mbpoll=how == "already there")
    rc, _err, log = run_ci(tmp_path, bin_dir)
    assert rc == 3
    assert log[-1] == GO
    assert ("apt-get install" in log) == (how == "installed by CI")


def test_ci_installs_chromium_and_its_driver_when_missing(tmp_path: Path) -> None:
    bin_dir = ci_bin(tmp_path, apt="installs", known=True, mbpoll=True, chromium=False)
    rc, _err, log = run_ci(tmp_path, bin_dir)
    assert log == ["apt-get install", "apt-get install",
                   GO]
    assert rc == 3
    assert (bin_dir / "chromium").exists() and (bin_dir / "chromedriver").exists()


def test_ci_fails_loudly_when_chromium_cannot_be_installed(tmp_path: Path) -> None:
    bin_dir = ci_bin(tmp_path, apt="fails", known=True, mbpoll=True, chromium=False)
    rc, err, log = run_ci(tmp_path, bin_dir)
    assert rc == 1 and "could not install chromium" in err
    assert not any(line.startswith("python3") for line in log), "CI went on without chromium"


def test_the_fake_path_hides_the_real_mbpoll(tmp_path: Path) -> None:
    """The tests above mean something only if the script cannot find a real mbpoll."""
    bin_dir = ci_bin(tmp_path, apt=None, known=False)
    env = dict(os.environ, PATH=str(bin_dir))
    probe = subprocess.run(
        [str(bin_dir / "bash"), "-c", "command -v mbpoll || echo none"],
        env=env, capture_output=True, text=True, check=True,
    )
    assert probe.stdout.strip() == "none"


def test_ci_installs_mosquitto_or_fails_loudly(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    bin_dir = ci_bin(tmp_path / "a", apt="installs", known=True, mbpoll=True, mosquitto=False)
    rc, _err, log = run_ci(tmp_path / "a", bin_dir)
    assert rc == 3 and log == ["apt-get install", GO]
    assert (bin_dir / "mosquitto").exists()
    (tmp_path / "b").mkdir()
    bin_dir = ci_bin(tmp_path / "b", apt="fails", known=True, mbpoll=True, mosquitto=False)
    rc, err, log = run_ci(tmp_path / "b", bin_dir)
    assert rc == 1 and "could not install mosquitto" in err
    assert not any(line.startswith("python3") for line in log), "CI went on without mosquitto"
