"""FMU instances created and freed in a non-main thread (as Dask workers do) leave the process
healthy: cosim keeps the FMU's library loaded instead of unloading it there (cosim/fmu.py,
`_free_instance`). Unloading a pythonfmu library from a thread made glibc abort the process at
exit in 6 of 6 runs of this script."""

import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent('''
    import threading
    from cosim.build import build_fmu
    from cosim.fmu import FmuInstance

    def work():
        for kind in ("vehicle", "bridge"):
            inst = FmuInstance.load(build_fmu(kind), kind, {})
            inst.enter_initialization(0.0, None)
            inst.exit_initialization(0.0)
            inst.terminate()

    worker = threading.Thread(target=work)
    worker.start()
    worker.join()
    print("done")
''')


def test_instances_freed_in_a_worker_thread_leave_a_clean_exit():
    for _ in range(2):
        proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert proc.stdout.strip() == "done"
