"""Ctrl-C interrupts a long batch promptly, and leaves the next solve as it would have been."""

import json
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import dircol

ROOT = pathlib.Path(__file__).resolve().parents[2]
BATCH = ROOT / "examples" / "cartpole_swingup_batch.toml"
CARTPOLE = ROOT / "examples" / "cartpole_swingup.toml"

# One chunk of 4096 swing-ups on one thread: about 20 s here, so an interrupt that waited for
# the chunk to finish would miss the deadline below by far.
CHILD = textwrap.dedent(
    """
    import json, pathlib, sys
    import dircol
    text = pathlib.Path(sys.argv[1]).read_text().replace("count = 1024", "count = 4096")
    text = text.replace('"../models/cartpole.xml"', json.dumps(sys.argv[2]))
    path = pathlib.Path(sys.argv[3]) / "long.toml"
    path.write_text(text)
    print("solving", flush=True)
    try:
        dircol.solve(path, threads=1)
        print("finished", flush=True)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
    after = dircol.solve(sys.argv[4])[0]
    print(json.dumps({"cost": after["cost"], "iterations": after["iterations"],
                      "q": after["q"].tolist()}), flush=True)
    """
)


def test_ctrl_c_interrupts_a_long_batch_and_the_next_solve_is_unaffected(tmp_path):
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(BATCH), str(ROOT / "models" / "cartpole.xml"), str(tmp_path), str(CARTPOLE)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout.readline().strip() == "solving"
        time.sleep(1.0)
        sent = time.perf_counter()
        child.send_signal(signal.SIGINT)
        assert child.stdout.readline().strip() == "interrupted"
        waited = time.perf_counter() - sent
        after = json.loads(child.stdout.readline())
        assert child.wait(timeout=60) == 0, child.stderr.read()
    finally:
        child.kill()
    assert waited < 3.0, f"the interrupt took {waited:.1f} s"
    expected = dircol.solve(CARTPOLE)[0]
    assert after["cost"] == expected["cost"]
    assert after["iterations"] == expected["iterations"]
    assert after["q"] == expected["q"].tolist()
