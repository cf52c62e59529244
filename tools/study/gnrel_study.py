#!/usr/bin/env python3
"""gnrel studies on Ray: seed populations and fault-recovery runs as independent `gnrel train` jobs.

A study is a small TOML file (see tools/study/README.md and tools/study/*.toml):

    name = "half-cheetah-recovery"
    robot = "half-cheetah"
    seeds = [11, 12, 13]
    faults = "all"              # "all" (every sensor and actuator fault), a list, or [] (nominal only)
    nominal = true              # also run the fault-free condition (default true)
    mode = "fine-tune"          # "fine-tune" (from `policy`) or "scratch"
    policy = "policies/half_cheetah.gnrl"
    steps = 20000               # environment steps per job
    eval_every = 2000           # evaluation cadence (steps)
    eval_episodes = 5
    [train]                     # any further `gnrel train` flags, by name without dashes
    width = 32

`run` expands it into one job per (condition, seed): `gnrel train --env ROBOT --seed S --steps N
--threads 1 --out STUDY/runs/CONDITION/seed-S [--fault F] [--init-from POLICY] ...`, each a Ray
task of one CPU. A job whose run directory holds a finished run of the asked length is skipped, one
with a checkpoint is resumed (`--resume`), so a killed or interrupted study continues where it
stopped and never redoes finished work. Results gather in the study directory: `runs/`, `study.json`
(the expanded jobs), `jobs.jsonl` (one line per finished job: wall time, Ray's scheduling delay,
exit status), `sessions.jsonl` (one line per driver session that ran to its end: Ray's start-up
time, wall time) and the report (`gnrel study-report`).

Cluster: by default the driver starts a local Ray cluster on this machine; `--address` (or Ray's
RAY_ADDRESS) attaches to an existing one (see tools/study/README.md for starting one on several
machines: the study directory and the gnrel binary must then be at the same path on every node,
e.g. on a shared file system).

usage: gnrel_study.py run STUDY.toml --out DIR [--address ADDR] [--cpus N] [--gnrel PATH]
       gnrel_study.py plan STUDY.toml --out DIR      (print the jobs, run nothing)
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MODES = ("fine-tune", "scratch")
# Flags the driver sets itself; a study's [train] table may not override them.
OWN_FLAGS = {"env", "seed", "steps", "out", "fault", "init-from", "resume", "force", "threads", "eval-every", "eval-episodes"}


class StudyError(Exception):
    """A study file or directory that cannot be used (exit status 2)."""


@dataclass
class Job:
    """One `gnrel train` run of a study."""

    condition: str  # "nominal" or the fault spec
    seed: int
    out: str  # run directory
    args: list[str] = field(default_factory=list)  # gnrel train arguments, without --resume/--force

    @property
    def name(self) -> str:
        return f"{self.condition}/seed-{self.seed}"


def condition_dir(condition: str) -> str:
    """A file-system name for a condition: `actuator:bthigh` -> `actuator-bthigh`."""
    return condition.replace(":", "-").replace("=", "-").replace("/", "-")


def robot_faults(gnrel: Path, robot: str) -> list[str]:
    """Every single fault of `robot` in the thesis's modes: each component's sensors, each actuator."""
    out = subprocess.run([str(gnrel), "graph", "--env", robot, "--json"], capture_output=True, text=True)
    if out.returncode != 0:
        raise StudyError(f"gnrel graph --env {robot}: {out.stderr.strip()}")
    g = json.loads(out.stdout)
    sensors = [f"sensor:{c['name']}" for c in g["components"] if c["obs"]]
    actuators = [f"actuator:{a['actuator']}" for a in g["actions"]]
    return sensors + actuators


def load_study(path: Path, gnrel: Path, out: Path) -> tuple[dict, list[Job], Path | None]:
    """Reads and checks a study file; returns it, its jobs (run directories relative to the study
    directory `out`) and the policy it fine-tunes from (or None). Fine-tuning jobs start from the
    study's own copy of that policy or checkpoint, `out/start-NAME` (made by `run`), so that a
    later change of the source file cannot disturb a study in progress."""
    try:
        spec = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise StudyError(f"{path}: {e}") from e
    known = {"name", "robot", "seeds", "faults", "nominal", "mode", "policy", "steps", "eval_every", "eval_episodes", "train"}
    unknown = sorted(set(spec) - known)
    if unknown:
        raise StudyError(f"{path}: unknown keys {unknown}; known: {sorted(known)}")
    for key in ("name", "robot", "seeds", "steps"):
        if key not in spec:
            raise StudyError(f"{path}: missing key {key!r}")
    seeds = spec["seeds"]
    if not (isinstance(seeds, list) and seeds and all(isinstance(s, int) and s >= 0 for s in seeds)) or len(set(seeds)) != len(seeds):
        raise StudyError(f"{path}: seeds must be a non-empty list of distinct non-negative integers")
    steps = spec["steps"]
    if not isinstance(steps, int) or steps < 1:
        raise StudyError(f"{path}: steps must be a positive integer")
    mode = spec.get("mode", "scratch")
    if mode not in MODES:
        raise StudyError(f"{path}: mode {mode!r}; valid: {', '.join(MODES)}")
    policy = None
    if mode == "fine-tune":
        if "policy" not in spec:
            raise StudyError(f"{path}: mode fine-tune needs the policy to start from (policy = \"...\")")
        policy = (path.parent / spec["policy"]).resolve()
        if not policy.is_file():
            policy = (ROOT / spec["policy"]).resolve()
        if not policy.is_file():
            raise StudyError(f"{path}: policy {spec['policy']} not found (relative to the study file or the repository)")
    faults = spec.get("faults", [])
    if faults == "all":
        faults = robot_faults(gnrel, spec["robot"])
    if not isinstance(faults, list) or not all(isinstance(f, str) for f in faults):
        raise StudyError(f"{path}: faults must be \"all\" or a list of fault specs")
    conditions = (["nominal"] if spec.get("nominal", True) else []) + faults
    if not conditions:
        raise StudyError(f"{path}: no conditions (nominal = false and no faults)")
    extra: list[str] = []
    for key, value in spec.get("train", {}).items():
        flag = key.replace("_", "-")
        if flag in OWN_FLAGS:
            raise StudyError(f"{path}: [train] may not set {flag} (the study sets it)")
        if isinstance(value, bool):
            if value:
                extra.append(f"--{flag}")
        else:
            extra += [f"--{flag}", ",".join(map(str, value)) if isinstance(value, list) else str(value)]
    jobs = []
    for condition in conditions:
        for seed in seeds:
            rel = f"runs/{condition_dir(condition)}/seed-{seed}"
            args = ["train", "--env", spec["robot"], "--seed", str(seed), "--steps", str(steps), "--threads", "1"]
            args += ["--eval-every", str(spec.get("eval_every", 10_000)), "--eval-episodes", str(spec.get("eval_episodes", 5))]
            if condition != "nominal":
                args += ["--fault", condition]
            if policy is not None:
                args += ["--init-from", str(out.resolve() / f"start-{policy.name}")]
            jobs.append(Job(condition, seed, rel, args + extra))
    return spec, jobs, policy


def job_state(run: Path, steps: int) -> str:
    """`done` (a finished run of `steps` steps), `resume` (a checkpoint), `fresh` (nothing to keep)."""
    summary = run / "summary.json"
    if summary.is_file():
        try:
            if json.loads(summary.read_text()).get("steps") == steps:
                return "done"
        except (OSError, json.JSONDecodeError):
            pass
    return "resume" if (run / "checkpoint.bin").is_file() else "fresh"


def _die_with_parent() -> None:
    """In the child: SIGTERM when the Ray worker that started it dies (gnrel train then writes a
    checkpoint and exits), so a killed study leaves no orphaned run holding its directory's lock."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def run_job(gnrel: str, study_dir: str, job: dict, steps: int, submitted: float) -> dict:
    """The body of one Ray task: runs (or resumes) one `gnrel train` job to completion."""
    started = time.time()
    run = Path(study_dir) / job["out"]
    state = job_state(run, steps)
    if state == "done":
        return {"job": job["out"], "status": "done", "returncode": 0, "queued_s": started - submitted, "train_s": 0.0,
                "start_time": started, "end_time": time.time()}
    run.parent.mkdir(parents=True, exist_ok=True)
    # A directory without a checkpoint holds at most a run that died before its first one.
    args = job["args"] + (["--resume"] if state == "resume" else ["--force"])
    with open(run.parent / f"{run.name}.log", "ab") as log:
        log.write(f"\n# {time.strftime('%Y-%m-%d %H:%M:%S')} {state}: gnrel {' '.join(args)} --out {run}\n".encode())
        log.flush()
        proc = subprocess.run([gnrel, *args, "--out", str(run)], stdout=log, stderr=log, preexec_fn=_die_with_parent)
    ended = time.time()
    status = "finished" if proc.returncode == 0 else f"failed ({proc.returncode})"
    return {"job": job["out"], "status": status, "returncode": proc.returncode, "queued_s": started - submitted, "train_s": ended - started,
            "started": state, "start_time": started, "end_time": ended}


def fmt_time(s: float) -> str:
    s = int(s)
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def run(args: argparse.Namespace) -> int:
    import ray

    gnrel = Path(args.gnrel).resolve()
    if not gnrel.is_file():
        raise StudyError(f"{gnrel}: no gnrel binary (build it: cargo build --release)")
    study_file = Path(args.study).resolve()
    out = Path(args.out).resolve()
    spec, jobs, policy = load_study(study_file, gnrel, out)
    out.mkdir(parents=True, exist_ok=True)
    recorded = out / "study.json"
    plan = {"study": spec, "study_file": str(study_file), "jobs": [asdict(j) for j in jobs]}
    if recorded.is_file():
        old = json.loads(recorded.read_text())
        if old.get("jobs") != plan["jobs"]:
            raise StudyError(f"{out} holds another study ({old.get('study', {}).get('name')}); use another --out")
    if policy is not None:
        snapshot = out / f"start-{policy.name}"
        if not snapshot.is_file():
            tmp = out / f".tmp-start-{policy.name}"
            tmp.write_bytes(policy.read_bytes())
            os.replace(tmp, snapshot)
            plan["policy_source"] = {"path": str(policy), "sha256": hashlib.sha256(snapshot.read_bytes()).hexdigest()}
        elif snapshot.read_bytes() != policy.read_bytes():
            print(f"note: {policy} changed since the study started; its jobs go on from the study's copy {snapshot}", flush=True)
        if recorded.is_file():
            plan["policy_source"] = json.loads(recorded.read_text()).get("policy_source", plan.get("policy_source"))
    tmp = recorded.with_name(".tmp-study.json")
    tmp.write_text(json.dumps(plan, indent=2) + "\n")
    os.replace(tmp, recorded)

    steps = spec["steps"]
    todo = [j for j in jobs if job_state(out / j.out, steps) != "done"]
    print(f"study {spec['name']}: {len(jobs)} jobs, {len(jobs) - len(todo)} already done, {len(todo)} to run", flush=True)
    if not todo:
        return 0
    init = {"address": args.address} if args.address else {"num_cpus": args.cpus}
    t_init = time.time()
    ray.init(**init, include_dashboard=False, logging_level="ERROR", log_to_driver=False)
    ray_init_s = time.time() - t_init
    task = ray.remote(num_cpus=1, max_retries=0)(run_job)
    t0 = time.time()
    pending = {task.remote(str(gnrel), str(out), asdict(j), steps, time.time()): j for j in todo}
    cpus = int(ray.cluster_resources().get("CPU", 1))
    done, failed, train_s = 0, 0, []
    last = 0.0
    with open(out / "jobs.jsonl", "a") as log:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=args.progress_every)
            for ref in ready:
                job = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except Exception as e:  # noqa: BLE001 - a task that died is reported, the others go on
                    result = {"job": job.out, "status": f"lost ({type(e).__name__})", "returncode": -1, "queued_s": 0.0, "train_s": 0.0}
                result["ended"] = time.strftime("%Y-%m-%dT%H:%M:%S")
                log.write(json.dumps(result) + "\n")
                log.flush()
                if result["returncode"] == 0:
                    done += 1
                    train_s.append(result["train_s"])
                else:
                    failed += 1
                    print(f"job {job.name} {result['status']}: see {out / job.out}.log", flush=True)
            now = time.time()
            if ready or now - last >= args.progress_every:
                last = now
                left = len(pending)
                running = min(left, cpus)
                per = sum(train_s) / len(train_s) if train_s else None
                eta = f", about {fmt_time(per * -(-left // cpus))} left" if per else ""
                print(f"[{fmt_time(now - t0)}] jobs: {done} done, {failed} failed, {running} running, {left - running} waiting{eta}", flush=True)
    ray.shutdown()
    session = {"started": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(t_init)), "address": args.address or "local", "cpus": cpus,
               "ray_init_s": ray_init_s, "wall_s": time.time() - t_init, "jobs_run": len(todo), "failed": failed}
    with open(out / "sessions.jsonl", "a") as log:
        log.write(json.dumps(session) + "\n")
    return 1 if failed else 0


def plan(args: argparse.Namespace) -> int:
    gnrel = Path(args.gnrel).resolve()
    out = Path(args.out)
    spec, jobs, _ = load_study(Path(args.study), gnrel, out)
    for j in jobs:
        print(f"{job_state(out / j.out, spec['steps']):>6}  gnrel {' '.join(j.args)} --out {out / j.out}")
    return 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    for name, helptext in (("run", "run (or continue) a study on Ray"), ("plan", "print a study's jobs and their state")):
        s = sub.add_parser(name, help=helptext)
        s.add_argument("study", help="the study file (TOML)")
        s.add_argument("--out", required=True, help="the study directory (runs/, study.json, jobs.jsonl)")
        s.add_argument("--gnrel", default=str(ROOT / "target/release/gnrel"), help="the gnrel binary (default: this checkout's release build)")
        if name == "run":
            s.add_argument("--address", default=None, help="attach to this Ray cluster (default: RAY_ADDRESS, else a local cluster)")
            s.add_argument("--cpus", type=int, default=os.cpu_count(), help="CPUs of the local cluster (default: all)")
            s.add_argument("--progress-every", type=float, default=30.0, help="seconds between progress lines")
    args = p.parse_args()
    if getattr(args, "address", None) is None and os.environ.get("RAY_ADDRESS"):
        args.address = os.environ["RAY_ADDRESS"]
    try:
        return run(args) if args.command == "run" else plan(args)
    except StudyError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
