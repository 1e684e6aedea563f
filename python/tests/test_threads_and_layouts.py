"""The GIL is released while Rust works (threads overlap, nobody deadlocks); strided, Fortran
and non-native arrays are read in their logical order."""

import threading
import time

import numpy as np

import podsearch
from conftest import PAPER, ROOM


def test_run_in_a_thread_while_python_reads_the_simulation():
    sim = podsearch.Simulation(podsearch.Scenario.load(ROOM), backend="cpu")
    done = threading.Event()
    errors = []

    def work():
        try:
            sim.run(15)
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)
        finally:
            done.set()

    t = threading.Thread(target=work)
    t.start()
    ticks, seen = 0, set()
    while not done.is_set():
        seen.add(sim.iteration)  # waits for the lock with the GIL released
        ticks += 1               # ... and Python keeps running meanwhile
        time.sleep(0.001)
    t.join(timeout=60)
    assert not t.is_alive() and not errors
    assert sim.iteration == 15 and max(seen, default=0) <= 15


def test_two_simulations_in_threads_equal_one_after_the_other():
    sc = podsearch.Scenario.load(PAPER)
    sims = [podsearch.Simulation(sc, backend="cpu") for _ in range(2)]
    threads = [threading.Thread(target=s.run, args=(10,)) for s in sims]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    ref = podsearch.Simulation(sc, backend="cpu")
    ref.run(10)
    for s in sims:
        np.testing.assert_array_equal(s.pod.view(np.uint32), ref.pod.view(np.uint32))


def test_strided_and_fortran_inputs():
    sc = podsearch.Scenario.load(PAPER)
    free, pod, robots = sc.free, sc.pod.astype(np.float64), sc.robots
    big = np.zeros((60, 60), dtype=bool)
    big[::2, ::2] = free
    f_free = np.asfortranarray(free)
    f_pod = np.asfortranarray(pod.astype(">f8"))  # big-endian too
    labels = podsearch.voronoi_labels(free, robots)
    np.testing.assert_array_equal(podsearch.voronoi_labels(big[::2, ::2], robots), labels)
    np.testing.assert_array_equal(podsearch.voronoi_labels(f_free, robots[:, :].copy(order="F")), labels)
    a = podsearch.Scenario(free, pod, robots)
    b = podsearch.Scenario(f_free, f_pod, robots.T.copy().T)
    np.testing.assert_array_equal(a.pod, b.pod)
    np.testing.assert_array_equal(a.pod, sc.pod)
    np.testing.assert_array_equal(b.free, free)
