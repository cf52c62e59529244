#!/usr/bin/env python3
"""gnrel studies on Ray: seed populations and fault-recovery runs as independent `gnrel train` jobs.

A study is a small TOML file (see tools/study/README.md and tools/study/*.toml):

    name = "half-cheetah-recovery"
    robot = "half-cheetah"      # a built-in robot; or robot_file = "PATH" (a robot file, docs/robots.md)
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
import fcntl
import hashlib
import json
import math
import os
import re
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
OWN_FLAGS = {"env", "robot", "seed", "steps", "out", "fault", "init-from", "resume", "force", "threads", "eval-every", "eval-episodes"}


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
    return condition.replace(":", "-").replace("=", "-").replace("/", "-").replace("@", "-at-")


def robot_flags(robot: str | None, robot_file: Path | None) -> list[str]:
    """How every gnrel command of the study names its robot: `--robot FILE` or `--env NAME`."""
    return ["--robot", str(robot_file)] if robot_file is not None else ["--env", str(robot)]


def robot_graph(gnrel: Path, robot: str | None, robot_file: Path | None = None) -> dict:
    """`gnrel graph --env ROBOT --json` (or `--robot FILE`): the robot's components and actuators
    (an unknown robot, or a malformed robot file, is refused by gnrel itself)."""
    if robot_file is None and not isinstance(robot, str):
        raise StudyError(f"robot must be a name, got {robot!r}")
    flags = robot_flags(robot, robot_file)
    what = robot_file if robot_file is not None else robot
    out = subprocess.run([str(gnrel), "graph", *flags, "--json"], capture_output=True, text=True)
    if out.returncode != 0:
        raise StudyError(f"robot {what!s}: {out.stderr.strip().removeprefix('error: ')}")
    # One random step: the robot's environment runs.
    step = subprocess.run([str(gnrel), "trace", *flags, "--policy", "random", "--steps", "1"], capture_output=True, text=True)
    if step.returncode != 0:
        raise StudyError(f"robot {what!s}: {step.stderr.strip().removeprefix('error: ')}")
    try:
        return json.loads(out.stdout)
    except json.JSONDecodeError as e:
        raise StudyError(f"gnrel graph {' '.join(flags)}: {e}") from e


def robot_faults(graph: dict) -> list[str]:
    """Every single fault of a robot in the thesis's modes: each component's sensors, each actuator."""
    sensors = [f"sensor:{c['name']}" for c in graph["components"] if c["obs"]]
    actuators = [f"actuator:{a['actuator']}" for a in graph["actions"]]
    return sensors + actuators


SENSOR_MODES = re.compile(r"^(occluded|stuck|noisy=(?P<sigma>[^=]+)|bias=(?P<bias>[^=]+))$")
ACTUATOR_MODES = re.compile(r"^(blocked|stuck|weak=(?P<k>[^=]+))$")


# The latest onset a fault may have (models/src/fault.rs, MAX_ONSET).
MAX_ONSET = 1_000_000


def check_fault(spec, graph: dict) -> str:
    """A fault as `gnrel train --fault` takes it (`sensor:NAME[:MODE][@STEP]`,
    `actuator:NAME[:MODE][@STEP]`, models/src/fault.rs): a name of this robot's and a mode of its kind with a strength in range;
    refused before any job starts otherwise."""
    if not isinstance(spec, str):
        raise StudyError(f"fault {spec!r}: a fault is written as a string, e.g. \"sensor:torso\"")
    # An onset `@STEP` (digits after the last '@'; the fault starts at that step of each episode).
    body, at, onset = spec.rpartition("@")
    if at:
        if not (onset.isascii() and onset.isdigit()) or int(onset) > MAX_ONSET:
            raise StudyError(f"fault {spec!r}: an onset is @STEP, a step of the episode in 0..={MAX_ONSET}")
    else:
        body = spec
    kind, _, rest = body.partition(":")
    names = {"sensor": {c["name"] for c in graph["components"]}, "actuator": {a["actuator"] for a in graph["actions"]}}
    names["actuator"] |= {a["joint"] for a in graph["actions"]}
    if kind not in names:
        raise StudyError(f"fault {spec!r}: expected sensor:NAME[:MODE][@STEP] or actuator:NAME[:MODE][@STEP]")
    # Names may hold ':' (the Fetch arm's robot0:…); a mode never does.
    name, mode = (rest, None) if rest in names[kind] or ":" not in rest else (rest.rpartition(":")[0], rest.rpartition(":")[2])
    if name not in names[kind]:
        raise StudyError(f"fault {spec!r}: no {kind} named {name!r}; valid: {', '.join(sorted(names[kind]))}")
    if mode is not None:
        m = (SENSOR_MODES if kind == "sensor" else ACTUATOR_MODES).match(mode)
        ok = m is not None
        # The strength of noisy (0..100 spreads), bias (-100..100) or weak (0..1).
        bounds = {"sigma": (0.0, 100.0), "bias": (-100.0, 100.0), "k": (0.0, 1.0)}
        for group, value in (m.groupdict().items() if m else []):
            if value is not None:
                try:
                    x = float(value)
                    ok = math.isfinite(x) and bounds[group][0] <= x <= bounds[group][1]
                except ValueError:
                    ok = False
        if not ok:
            valid = "occluded, stuck, noisy=SIGMA (0..100), bias=B (-100..100)" if kind == "sensor" else "blocked, stuck, weak=K (0..1)"
            raise StudyError(f"fault {spec!r}: mode {mode!r}; valid: {valid}")
    return spec


def positive_int(path: Path, key: str, value) -> int:
    """A count the study file gives: an integer ≥ 1 (TOML's booleans are not counts)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise StudyError(f"{path}: {key} must be a positive integer, got {value!r}")
    return value


def load_study(path: Path, gnrel: Path, out: Path) -> tuple[dict, list[Job], Path | None]:
    """[`read_study`], with any malformed value the checks did not name refused in one line."""
    try:
        return read_study(path, gnrel, out)
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise StudyError(f"{path}: malformed study file ({type(e).__name__}: {e})") from e


def read_study(path: Path, gnrel: Path, out: Path) -> tuple[dict, list[Job], Path | None]:
    """Reads and checks a study file; returns it, its jobs (run directories relative to the study
    directory `out`) and the policy it fine-tunes from (or None). Fine-tuning jobs start from the
    study's own copy of that policy or checkpoint, `out/start-NAME` (made by `run`), so that a
    later change of the source file cannot disturb a study in progress."""
    # Untrusted: a regular file of at most 1 MiB (a FIFO or a device is never read).
    try:
        if not path.is_file():
            raise StudyError(f"{path}: not a regular file (a study file is a TOML file)")
        if path.stat().st_size > 1 << 20:
            raise StudyError(f"{path}: {path.stat().st_size} bytes, more than a study file may have (1 MiB)")
        spec = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise StudyError(f"{path}: {e}") from e
    known = {"name", "robot", "robot_file", "seeds", "faults", "nominal", "mode", "policy", "steps", "eval_every", "eval_episodes", "train"}
    unknown = sorted(set(spec) - known)
    if unknown:
        raise StudyError(f"{path}: unknown keys {unknown}; known: {sorted(known)}")
    for key in ("name", "seeds", "steps"):
        if key not in spec:
            raise StudyError(f"{path}: missing key {key!r}")
    if ("robot" in spec) == ("robot_file" in spec):
        raise StudyError(f"{path}: give the robot as robot = \"NAME\" (a built-in) or robot_file = \"FILE\" (a robot file), exactly one")
    robot_file = None
    if "robot_file" in spec:
        if not isinstance(spec["robot_file"], str) or not spec["robot_file"]:
            raise StudyError(f"{path}: robot_file must be the path of a robot file")
        robot_file = (path.parent / spec["robot_file"]).resolve()
        if not robot_file.is_file():
            robot_file = (ROOT / spec["robot_file"]).resolve()
        if not robot_file.is_file():
            raise StudyError(f"{path}: robot_file {spec['robot_file']} not found (relative to the study file or the repository)")
    if not isinstance(spec["name"], str) or not spec["name"]:
        raise StudyError(f"{path}: name must be a non-empty string")
    seeds = spec["seeds"]
    seeds_ok = isinstance(seeds, list) and seeds and all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**63 for s in seeds)
    if not seeds_ok or len(set(seeds)) != len(seeds):
        raise StudyError(f"{path}: seeds must be a non-empty list of distinct non-negative integers, got {seeds!r}")
    steps = positive_int(path, "steps", spec["steps"])
    for key in ("eval_every", "eval_episodes"):
        if key in spec:
            positive_int(path, key, spec[key])
    if not isinstance(spec.get("nominal", True), bool):
        raise StudyError(f"{path}: nominal must be true or false")
    try:
        graph = robot_graph(gnrel, spec.get("robot"), robot_file)
    except StudyError as e:
        raise StudyError(f"{path}: {e}") from e
    if robot_file is not None:
        # The robot's name, as its blobs, runs and reports name it; the file goes to every job.
        spec["robot"] = graph["robot"]
        spec["robot_file"] = str(robot_file)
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
        faults = robot_faults(graph)
    if not isinstance(faults, list):
        raise StudyError(f"{path}: faults must be \"all\" or a list of fault specs")
    try:
        faults = [check_fault(f, graph) for f in faults]
    except StudyError as e:
        raise StudyError(f"{path}: {e}") from e
    conditions = (["nominal"] if spec.get("nominal", True) else []) + faults
    if not conditions:
        raise StudyError(f"{path}: no conditions (nominal = false and no faults)")
    dirs = [condition_dir(c) for c in conditions]
    twice = sorted({c for c, d in zip(conditions, dirs) if dirs.count(d) > 1})
    if twice:
        raise StudyError(f"{path}: conditions given twice (or sharing a run directory): {', '.join(twice)}")
    train = spec.get("train", {})
    if not isinstance(train, dict):
        raise StudyError(f"{path}: [train] must be a table of gnrel train flags")
    for key, value in train.items():
        scalar = (bool, int, float, str)
        if not (isinstance(value, scalar) or (isinstance(value, list) and all(isinstance(v, scalar) and not isinstance(v, bool) for v in value))):
            raise StudyError(f"{path}: [train] {key} = {value!r}: a flag's value is a number, a string, a boolean or a list of numbers")
        if isinstance(value, float) and not math.isfinite(value):
            raise StudyError(f"{path}: [train] {key} = {value!r} is not a finite number")
    extra: list[str] = []
    for key, value in train.items():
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
            args = ["train", *robot_flags(spec["robot"], robot_file), "--seed", str(seed), "--steps", str(steps), "--threads", "1"]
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
    if out.exists() and not out.is_dir():
        raise StudyError(f"{out}: exists and is not a directory")
    recorded = out / "study.json"
    plan = {"study": spec, "study_file": str(study_file), "jobs": [asdict(j) for j in jobs]}
    if recorded.is_file():
        try:
            old = json.loads(recorded.read_text())
            old_jobs = old.get("jobs") if isinstance(old, dict) else None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            old, old_jobs = {}, None
        if old_jobs != plan["jobs"]:
            # A plan none of whose jobs ever started (e.g. refused) blocks nothing.
            started = [j for j in (old_jobs or []) if isinstance(j, dict) and isinstance(j.get("out"), str) and (out / j["out"]).exists()]
            if started or old_jobs is None:
                name = old.get("study", {}).get("name") if isinstance(old, dict) and isinstance(old.get("study"), dict) else None
                raise StudyError(f"{out} holds another study ({name}); use another --out")
    out.mkdir(parents=True, exist_ok=True)
    # One driver per study directory (the lock gnrel's run and report directories use).
    lock = open(out / ".lock", "a+")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise StudyError(f"{out} is in use by another study driver; wait for it to finish or stop it first") from None
    lock.seek(0)
    lock.truncate()
    lock.write(f"{os.getpid()}\n")
    lock.flush()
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
