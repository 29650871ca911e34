"""The include rule (tests/lint/layers.py): the repository follows it, and planted
violations, direct and through a header, are refused with file:line."""
import subprocess
from pathlib import Path

from lintkit import plant, run_lint

ROOT = Path(__file__).resolve().parents[2]
LAYERS = ROOT / "tests" / "lint" / "layers.py"
DIRS = ["-I", "proto", "-I", "build/gen", "-I", "firmware", "-I", "host", "-I", "build/third_party/monocypher"]


def run(root: Path) -> subprocess.CompletedProcess:
    return run_lint(LAYERS, root, *DIRS)


def test_the_repository_follows_the_rule():
    r = run(ROOT)
    assert r.returncode == 0, r.stderr
    assert "follow the rule" in r.stdout


def test_allowed_edges_pass(tmp_path):
    plant(tmp_path, {"proto/tsc_codec.h": "\n",
                     "firmware/core/tsc_types.h": "\n",
                     "firmware/core/tsc_reg.h": '#include "core/tsc_types.h"\n#include "tsc_codec.h"\n',
                     "firmware/robot/tsc_robot.c": '#include "core/tsc_reg.h"\n'})
    r = run(tmp_path)
    assert r.returncode == 0, r.stderr


def test_a_core_module_including_the_host_is_refused(tmp_path):
    plant(tmp_path, {"host/opt/tsc_opt.h": "\n",
                     "firmware/core/tsc_reg.c": '/* planted */\n#include "opt/tsc_opt.h"\n'})
    r = run(tmp_path)
    assert r.returncode == 1
    assert "firmware/core/tsc_reg.c:2: layer 'core' may not include host/opt/tsc_opt.h, layer 'opt'" in r.stderr


def test_the_regulator_pulled_in_through_a_port_header_is_refused(tmp_path):
    plant(tmp_path, {"firmware/core/tsc_node.h": "\n",
                     "firmware/port/tsc_port.h": '#include "core/tsc_node.h"\n',
                     "host/dispatch/tsc_dispatch_main.c": '#include "port/tsc_port.h"\n'})
    r = run(tmp_path)
    assert r.returncode == 1
    assert ("host/dispatch/tsc_dispatch_main.c:1: layer 'dispatch' may not include firmware/core/tsc_node.h, "
            "layer 'core' (through firmware/port/tsc_port.h)") in r.stderr
    assert r.stderr.count("may not include") == 1, r.stderr  # the port itself may include the node


def test_an_include_that_resolves_nowhere_is_reported(tmp_path):
    plant(tmp_path, {"firmware/kobuki/tsc_kobuki.c": '#include "kobuki/missing.h"\n'})
    r = run(tmp_path)
    assert r.returncode == 1
    assert 'firmware/kobuki/tsc_kobuki.c:1: cannot resolve #include "kobuki/missing.h"' in r.stderr


def compile_command(obj: str) -> list:
    """The compiler command make would run for one object (make -n, nothing built)."""
    r = subprocess.run(["make", "-s", "-n", "-B", "--no-print-directory", obj], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    line = next(ln for ln in r.stdout.splitlines() if " -c " in ln and obj in ln)
    return line.split()


def test_each_layer_is_compiled_with_only_the_include_paths_below_it():
    # proto sees itself and the generated tables; firmware adds its own tree; host adds both
    proto = compile_command("build/obj/proto/tsc_codec.o")
    firmware = compile_command("build/obj/firmware/core/tsc_wpq.o")
    host = compile_command("build/obj/host/opt/tsc_opt.o")
    assert "-Iproto" in proto and "-Ifirmware" not in proto and "-Ihost" not in proto
    assert "-Ifirmware" in firmware and "-Ihost" not in firmware
    assert "-Ifirmware" in host and "-Ihost" in host
