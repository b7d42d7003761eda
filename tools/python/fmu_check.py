#!/usr/bin/env python3
"""Checks an FMU written by `aeroplant fmu` with FMPy (the Python FMI importer); prints one JSON
object per run on the last line. Used by the Rust test module tests/it/fmu.rs, which compares the
figures with its own run of `aeroplant simulate` and asserts; this script only measures.

    fmu_check.py validate FMU
        fmpy.validation.validate_fmu: the list of problems.
    fmu_check.py doublet FMU RECORDING.csv
        fmpy.simulate_fmu with the commands of an `aeroplant simulate` CSV recording (its cmd:*
        columns, zero-order hold at the plant step); max |FMU - recording| over every output;
        and the same with the recorded commands set directly (fmi2SetReal, one doStep per row).
    fmu_check.py instances FMU
        two instances in one process, stepped alternately with different inputs, against each run
        alone; instantiate -> terminate -> free -> instantiate again; fmi2Reset; a doStep that is
        not a whole multiple of dt_s (status and logged message); the log of a bad value.
    fmu_check.py timing FMU [--steps N]
        cost of one doStep (h = dt_s) through FMPy, time.perf_counter over N steps.
"""

import argparse
import ctypes
import json
import shutil
import sys
import tempfile
import time

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy import calloc, free
from fmpy.validation import validate_fmu


def read_recording(path):
    """Column names (units stripped) and rows of an aeroplant CSV recording."""
    with open(path) as f:
        header = f.readline().strip().split(",")
        names = [h.split(" [")[0].strip() for h in header]
        data = np.loadtxt(f, delimiter=",", ndmin=2)
    return names, data


def variables(md):
    by_causality = {"input": [], "output": [], "parameter": []}
    for v in md.modelVariables:
        if v.causality in by_causality:
            by_causality[v.causality].append(v)
    return by_causality


def cmd_validate(args):
    problems = validate_fmu(args.fmu)
    return {"problems": problems}


def cmd_doublet(args):
    md = read_model_description(args.fmu)
    dt = float(md.defaultExperiment.stepSize)
    names, data = read_recording(args.recording)
    col = {n: i for i, n in enumerate(names)}
    # The surface commands; gust velocity inputs keep their start value 0 (calm air, as in a
    # recording made without --gust).
    inputs = [v for v in variables(md)["input"] if v.name.startswith("delta_cmd_")]
    outputs = variables(md)["output"]
    steps = data[:, col["step_index"]].astype(np.int64)
    n = len(steps)
    # Row i of the recording holds the command of step i - 1 (held over [t_{i-1}, t_i)): the
    # FMU gets it at t_{i-1}. A piecewise-constant table: every change is a repeated time.
    times = [0.0]
    values = [[float(data[0, col["cmd:" + v.name[len("delta_cmd_"):]]]) for v in inputs]]
    for i in range(n):
        k = int(steps[i]) - 1
        u = [float(data[i, col["cmd:" + v.name[len("delta_cmd_"):]]]) for v in inputs]
        if u != values[-1]:
            times.append(k * dt)
            values.append(values[-1])
            times.append(k * dt)
            values.append(u)
    times.append(n * dt)
    values.append(values[-1])
    signals = np.array(
        [(t, *u) for t, u in zip(times, values)],
        dtype=[("time", np.float64)] + [(v.name, np.float64) for v in inputs],
    )
    res = simulate_fmu(
        args.fmu,
        start_time=0.0,
        stop_time=n * dt,
        output_interval=dt,
        input=signals,
        output=[v.name for v in outputs],
    )
    # FMPy records t = 0 (after initialisation) and then after every doStep.
    if len(res) != n + 1:
        return {"error": f"FMPy returned {len(res)} rows for {n} steps"}
    max_abs = 0.0
    worst = None
    per_signal = {}
    for v in outputs:
        if v.name not in col:
            return {"error": f"output {v.name} is not in the recording"}
        d = float(np.max(np.abs(res[v.name][1:] - data[:, col[v.name]])))
        per_signal[v.name] = d
        if d > max_abs or worst is None:
            max_abs, worst = d, v.name
    # The same commands set directly (fmi2SetReal of the recorded values, one doStep per row):
    # no input interpolation in between, so any difference would be the FMU's own.
    unzipdir = extract(args.fmu)
    try:
        s = Slave(unzipdir, md, "direct", Log())
        cmds = [[float(data[i, col["cmd:" + v.name[len("delta_cmd_"):]]]) for v in inputs] for i in range(n)]
        direct = np.array([s.step(u) for u in cmds])
        s.close()
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)
    ref = np.stack([data[:, col[v.name]] for v in outputs], axis=1)
    direct_max = float(np.max(np.abs(direct - ref)))
    t_err = float(np.max(np.abs(res["time"][1:] - data[:, col["sim_time_s"]])))
    moved = max(float(np.max(np.abs(data[:, col[v.name]] - data[0, col[v.name]]))) for v in outputs)
    return {
        "rows": n,
        "outputs": len(outputs),
        "dt_s": dt,
        "max_abs_diff": max_abs,
        "direct_max_abs_diff": direct_max,
        "worst_signal": worst,
        "max_time_diff": t_err,
        "max_output_excursion": moved,
        "per_signal": per_signal,
    }


class Log:
    """An FMI logger callback that keeps the messages (FMPy's native proxy formats the
    variadic arguments before the Python function sees them)."""

    def __init__(self):
        self.messages = []

        def log(env, instance, status, category, message):
            self.messages.append((int(status), category.decode(), message.decode()))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(log)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(self.callbacks))


class Slave:
    def __init__(self, unzipdir, md, name, log):
        self.md = md
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate(callbacks=log.callbacks)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        v = variables(md)
        self.in_vr = [x.valueReference for x in v["input"]]
        self.out_vr = [x.valueReference for x in v["output"]]
        self.start = [float(x.start) for x in v["input"]]
        self.dt = float(md.defaultExperiment.stepSize)
        self.t = 0.0
        self.k = 0

    def step(self, u):
        self.fmu.setReal(self.in_vr, u)
        self.fmu.doStep(currentCommunicationPoint=self.k * self.dt, communicationStepSize=self.dt)
        self.k += 1
        return self.fmu.getReal(self.out_vr)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def pattern(start, surface, amplitude, n):
    """A doublet on one surface: +A for n/4 steps from n/8, then -A."""
    out = []
    for k in range(n):
        u = list(start)
        if n // 8 <= k < n // 8 + n // 4:
            u[surface] += amplitude
        elif n // 8 + n // 4 <= k < n // 8 + n // 2:
            u[surface] -= amplitude
        out.append(u)
    return out


def run_alone(unzipdir, md, log, us):
    s = Slave(unzipdir, md, "alone", log)
    ys = [s.step(u) for u in us]
    s.close()
    return np.array(ys)


def cmd_instances(args):
    md = read_model_description(args.fmu)
    unzipdir = extract(args.fmu)
    try:
        log = Log()
        n = 400
        probe = Slave(unzipdir, md, "probe", log)
        start = probe.start
        probe.close()
        ua = pattern(start, 0, 0.02, n)
        ub = pattern(start, len(start) - 1, -0.03, n)
        ref_a = run_alone(unzipdir, md, log, ua)
        ref_b = run_alone(unzipdir, md, log, ub)
        # Two instances alive at once, stepped alternately.
        a = Slave(unzipdir, md, "a", log)
        b = Slave(unzipdir, md, "b", log)
        ya, yb = [], []
        for k in range(n):
            ya.append(a.step(ua[k]))
            yb.append(b.step(ub[k]))
        a.close()
        b.close()
        ya, yb = np.array(ya), np.array(yb)
        # Instantiate -> terminate -> free -> instantiate again: the same run again.
        again = run_alone(unzipdir, md, log, ua)
        # fmi2Reset: back to trim, the same run once more.
        r = Slave(unzipdir, md, "reset", log)
        for k in range(n // 2):
            r.step(ub[k])
        r.fmu.reset()
        r.fmu.setupExperiment(startTime=0.0)
        r.fmu.enterInitializationMode()
        r.fmu.exitInitializationMode()
        r.k = 0
        after_reset = np.array([r.step(u) for u in ua])
        r.close()
        # A communication step that is not a whole multiple of dt_s: refused, state unchanged.
        s = Slave(unzipdir, md, "bad-step", log)
        y1 = s.step(ua[0])
        before = len(log.messages)
        status = None
        try:
            s.fmu.doStep(currentCommunicationPoint=s.dt, communicationStepSize=1.5 * s.dt)
            status = 0
        except FMICallException as e:
            status = e.status
        bad_step_messages = [m for m in log.messages[before:]]
        y2 = s.step(ua[1])
        s.close()
        unchanged = run_alone(unzipdir, md, log, ua[:2])
        # An input outside the position limits: refused with a message.
        s = Slave(unzipdir, md, "bad-input", log)
        before = len(log.messages)
        bad_input_status = 0
        try:
            s.fmu.setReal([s.in_vr[0]], [10.0])
        except FMICallException as e:
            bad_input_status = e.status
        bad_input_messages = log.messages[before:]
        s.close()
        return {
            "steps": n,
            "a_moved": float(np.max(np.abs(ref_a - ref_a[0]))),
            "b_moved": float(np.max(np.abs(ref_b - ref_b[0]))),
            "a_vs_b": float(np.max(np.abs(ref_a - ref_b))),
            "together_vs_alone_a": float(np.max(np.abs(ya - ref_a))),
            "together_vs_alone_b": float(np.max(np.abs(yb - ref_b))),
            "reinstantiated_vs_first": float(np.max(np.abs(again - ref_a))),
            "after_reset_vs_first": float(np.max(np.abs(after_reset - ref_a))),
            "bad_step_status": status,
            "bad_step_messages": bad_step_messages,
            "after_bad_step_vs_clean": float(
                np.max(np.abs(np.array([y1, y2]) - unchanged))
            ),
            "bad_input_status": bad_input_status,
            "bad_input_messages": bad_input_messages,
        }
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)


def cmd_timing(args):
    md = read_model_description(args.fmu)
    unzipdir = extract(args.fmu)
    try:
        log = Log()
        s = Slave(unzipdir, md, "timing", log)
        n = args.steps
        dt = s.dt
        f = s.fmu
        t0 = time.perf_counter()
        for k in range(n):
            f.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
        do_step = (time.perf_counter() - t0) / n
        s.k = n
        us = pattern(s.start, 0, 0.01, n)
        t0 = time.perf_counter()
        for k in range(n):
            s.step(us[k])
        full = (time.perf_counter() - t0) / n
        s.close()
        return {
            "steps": n,
            "do_step_us": do_step * 1e6,
            "set_do_get_us": full * 1e6,
            "python": sys.version.split()[0],
        }
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    v = sub.add_parser("validate")
    v.add_argument("fmu")
    d = sub.add_parser("doublet")
    d.add_argument("fmu")
    d.add_argument("recording")
    i = sub.add_parser("instances")
    i.add_argument("fmu")
    t = sub.add_parser("timing")
    t.add_argument("fmu")
    t.add_argument("--steps", type=int, default=20000)
    args = p.parse_args()
    out = {"validate": cmd_validate, "doublet": cmd_doublet, "instances": cmd_instances, "timing": cmd_timing}[
        args.cmd
    ](args)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
