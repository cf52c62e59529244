#!/usr/bin/env python3
"""gnrel studies on Ray: seed populations and fault-recovery runs as independent `gnrel train` jobs, and
fault sweeps (policies × shifts × seeds) as independent `gnrel faults` jobs.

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

A **sweep study** (`kind = "sweep"`) runs `gnrel faults` instead, one job per (policy, shift, seed):

    name = "half-cheetah-shifts"
    kind = "sweep"
    robot = "half-cheetah"      # or robot_file = "PATH"
    policies = ["results/studies/population-half-cheetah/runs/nominal/seed-*/policy.gnrl"]   # paths or globs
    shifts = ["none", "mass=1.2", "obs-noise=0.1"]   # "none": the robot as built; else as gnrel faults --shift takes them
    seeds = [0]                 # each sweep's --seed
    episodes = 10               # each sweep's --episodes
    [faults]                    # any further `gnrel faults` flags, by name without dashes
    thesis_modes = true

Every policy is copied into the study (`STUDY/policies/LABEL.gnrl`, SHA-256 in study.json) and each job
`gnrel faults --policy STUDY/policies/LABEL.gnrl --episodes N --seed S [--shift X] --threads 1 --out
STUDY/sweeps/LABEL/SHIFT/seed-S` is one Ray task; a job whose directory holds the `faults.json` of its
own blob, seed, episodes and shift is done and never redone (a sweep writes its report whole or not at
all, so an interrupted one runs again). `gnrel study-report` then reports over all of them.

`run` expands a training study into one job per (condition, seed): `gnrel train --env ROBOT --seed S --steps N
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

usage: gnrel_study.py run STUDY.toml --out DIR [--address ADDR] [--cpus N] [--gnrel PATH]   (either kind)
       gnrel_study.py plan STUDY.toml --out DIR      (print the jobs, run nothing)
"""
from __future__ import annotations

import argparse
import fcntl
import glob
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
# The same of a sweep study's [faults] table.
OWN_SWEEP_FLAGS = {"robot", "policy", "episodes", "seed", "shift", "out", "force", "threads", "critic"}
KINDS = ("train", "sweep")
# The most episodes per condition gnrel runs (src/cli/shared.rs, MAX_EPISODES).
MAX_EPISODES = 100_000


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


@dataclass
class SweepJob:
    """One `gnrel faults` run of a sweep study."""

    policy: str  # the policy's label (its copy: policies/LABEL.gnrl)
    shift: str  # "none" or the shift spec
    seed: int
    episodes: int
    out: str  # report directory
    args: list[str] = field(default_factory=list)  # gnrel faults arguments, without --force

    @property
    def name(self) -> str:
        return f"{self.policy}/{self.shift}/seed-{self.seed}"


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


def common_keys(path: Path, spec: dict, known: set[str], required: tuple[str, ...], kind: str) -> tuple[Path | None, list[int]]:
    """What every study file has, checked: no unknown key, the required ones, a name, the robot
    (`robot` or `robot_file`, exactly one; the file relative to the study file or the repository)
    and distinct non-negative seeds. Returns the robot file (or None) and the seeds."""
    unknown = sorted(set(spec) - known)
    if unknown:
        raise StudyError(f"{path}: unknown keys {unknown}; known{kind}: {sorted(known)}")
    for key in required:
        if key not in spec:
            raise StudyError(f"{path}: missing key {key!r}")
    if not isinstance(spec["name"], str) or not spec["name"]:
        raise StudyError(f"{path}: name must be a non-empty string")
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
    seeds = spec["seeds"]
    seeds_ok = isinstance(seeds, list) and seeds and all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**63 for s in seeds)
    if not seeds_ok or len(set(seeds)) != len(seeds):
        raise StudyError(f"{path}: seeds must be a non-empty list of distinct non-negative integers, got {seeds!r}")
    return robot_file, seeds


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
    kind = spec.get("kind", "train")
    if kind not in KINDS:
        raise StudyError(f"{path}: kind {kind!r}; valid: {', '.join(KINDS)}")
    if kind == "sweep":
        return read_sweep_study(path, spec, gnrel, out)
    known = {"name", "kind", "robot", "robot_file", "seeds", "faults", "nominal", "mode", "policy", "steps", "eval_every", "eval_episodes", "train"}
    robot_file, seeds = common_keys(path, spec, known, ("name", "seeds", "steps"), "")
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
    extra = flag_args(path, "train", spec.get("train", {}), OWN_FLAGS)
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


# `gnrel faults --shift` (models/src/shift.rs, Shift::parse): factors in 0.1..=10, noise σ in 0..=10.
SHIFT = re.compile(r"^(?:(?P<kind>mass|friction|actuator|damping|obs-noise)=(?P<value>[^=]+)|obs-delay|random=(?P<seed>[0-9]+))$")


def check_shift(spec) -> str:
    """A shift as `gnrel faults --shift` takes it, or "none" (the robot as built)."""
    if spec == "none":
        return spec
    m = SHIFT.match(spec) if isinstance(spec, str) else None
    ok = m is not None
    if m and m.group("kind"):
        try:
            v = float(m.group("value"))
            lo, hi = (0.0, 10.0) if m.group("kind") == "obs-noise" else (0.1, 10.0)
            ok = math.isfinite(v) and lo <= v <= hi
        except ValueError:
            ok = False
    if m and m.group("seed") is not None:
        ok = int(m.group("seed")) < 2**64
    if not ok:
        raise StudyError(f"shift {spec!r}: expected none, mass=K, friction=K, actuator=K, damping=K (K in 0.1..10), "
                         "obs-noise=SIGMA (0..10), obs-delay or random=SEED")
    return spec


def same_shift(recorded, spec: str) -> bool:
    """Whether a report's `shift` record is the study's shift `spec` (numbers compared as numbers:
    gnrel writes `mass=1` for `mass=1.0`)."""
    if spec == "none":
        return recorded is None
    if not isinstance(recorded, dict) or not isinstance(recorded.get("spec"), str):
        return False
    (k1, _, v1), (k2, _, v2) = recorded["spec"].partition("="), spec.partition("=")
    if k1 != k2:
        return False
    try:
        return float(v1) == float(v2) if v1 or v2 else True
    except ValueError:
        return v1 == v2


def policy_labels(paths: list[Path]) -> list[str]:
    """Short distinct names of the policies: the last components of each path (without `.gnrl`,
    and without a final `policy` — a run's `RUN/policy.gnrl` is named by its run), as few as
    keep them distinct, joined by `-` (`seed-2`, `seed-3`, `half_cheetah`)."""
    stems = [p.with_suffix("") for p in paths]
    parts = [(s.parent if s.name == "policy" else s).parts for s in stems]
    for depth in range(1, max(len(p) for p in parts) + 1):
        labels = ["-".join(p[-depth:]).lstrip("/") for p in parts]
        if len(set(labels)) == len(labels):
            return labels
    return ["-".join(p).lstrip("/") for p in parts]


def find_policies(path: Path, entries) -> list[Path]:
    """The study's policies: each entry a path or a glob pattern, relative to the study file or
    to the repository; every one a regular file, none twice."""
    if not isinstance(entries, list) or not entries or not all(isinstance(e, str) and e for e in entries):
        raise StudyError(f"{path}: policies must be a non-empty list of blob paths or glob patterns")
    found: list[Path] = []
    for entry in entries:
        hits: list[Path] = []
        for base in (path.parent, ROOT):
            if any(c in entry for c in "*?["):
                pattern = entry if Path(entry).is_absolute() else str(base / entry)
                hits = sorted(Path(h).resolve() for h in glob.glob(pattern))
            elif (base / entry).is_file():
                hits = [(base / entry).resolve()]
            if hits:
                break
        if not hits:
            raise StudyError(f"{path}: policy {entry} not found (relative to the study file or the repository)")
        for h in hits:
            if not h.is_file():
                raise StudyError(f"{path}: policy {h} is not a regular file")
            if h.stat().st_size > 16 << 20:
                raise StudyError(f"{path}: policy {h}: {h.stat().st_size} bytes, more than a blob may have")
            if h in found:
                raise StudyError(f"{path}: policy {h} given twice")
            found.append(h)
    return found


def read_sweep_study(path: Path, spec: dict, gnrel: Path, out: Path) -> tuple[dict, list[SweepJob], None]:
    """A sweep study (`kind = "sweep"`): its policies × shifts × seeds as `gnrel faults` jobs, every
    policy checked to be a blob of the study's robot and every shift well formed before anything
    runs. Jobs read the study's own copies of the policies, `out/policies/LABEL.gnrl`."""
    known = {"name", "kind", "robot", "robot_file", "policies", "shifts", "seeds", "episodes", "faults"}
    robot_file, seeds = common_keys(path, spec, known, ("name", "policies", "seeds"), " for a sweep study")
    episodes = positive_int(path, "episodes", spec.get("episodes", 10))
    if episodes > MAX_EPISODES:
        raise StudyError(f"{path}: episodes must be at most {MAX_EPISODES}, got {episodes}")
    shifts = spec.get("shifts", ["none"])
    if not isinstance(shifts, list) or not shifts:
        raise StudyError(f"{path}: shifts must be a non-empty list (\"none\" for the robot as built)")
    try:
        shifts = [check_shift(x) for x in shifts]
    except StudyError as e:
        raise StudyError(f"{path}: {e}") from e
    dirs = [condition_dir(x) for x in shifts]
    twice = sorted({x for x, d in zip(shifts, dirs) if dirs.count(d) > 1})
    if twice:
        raise StudyError(f"{path}: shifts given twice: {', '.join(twice)}")
    try:
        graph = robot_graph(gnrel, spec.get("robot"), robot_file)
    except StudyError as e:
        raise StudyError(f"{path}: {e}") from e
    spec["robot"] = graph["robot"]
    if robot_file is not None:
        spec["robot_file"] = str(robot_file)
    policies = find_policies(path, spec["policies"])
    labels = policy_labels(policies)
    if len(set(labels)) != len(labels):
        raise StudyError(f"{path}: two policies share the name {sorted({l for l in labels if labels.count(l) > 1})}")
    # Each blob is one of this robot's: gnrel itself reads it and runs one step.
    file_flags = ["--robot", str(robot_file)] if robot_file is not None else []
    for p in policies:
        env_flags = file_flags or ["--env", str(spec["robot"])]
        step = subprocess.run([str(gnrel), "trace", *env_flags, "--policy", str(p), "--steps", "1"], capture_output=True, text=True)
        if step.returncode != 0:
            raise StudyError(f"{path}: policy {p}: {step.stderr.strip().splitlines()[-1].removeprefix('error: ') if step.stderr.strip() else 'refused'}")
    extra = flag_args(path, "faults", spec.get("faults", {}), OWN_SWEEP_FLAGS)
    spec["policies"] = [str(p) for p in policies]
    spec["labels"] = labels
    spec["shifts"] = shifts
    spec["episodes"] = episodes
    jobs = []
    for label in labels:
        for shift in shifts:
            for seed in seeds:
                rel = f"sweeps/{label}/{condition_dir(shift)}/seed-{seed}"
                args = ["faults", *file_flags, "--policy", str(out.resolve() / "policies" / f"{label}.gnrl")]
                args += ["--episodes", str(episodes), "--seed", str(seed), "--threads", "1"]
                if shift != "none":
                    args += ["--shift", shift]
                jobs.append(SweepJob(label, shift, seed, episodes, rel, args + extra))
    return spec, jobs, None


def sweep_state(report: Path, job: dict, sha256: str) -> str:
    """`done` when `report` holds the `faults.json` of the job's own blob (its SHA-256), seed,
    episodes and shift; `fresh` otherwise (a sweep has no checkpoint: it runs again)."""
    f = report / "faults.json"
    try:
        if f.is_file() and f.stat().st_size <= 64 << 20:
            r = json.loads(f.read_text())
            if (isinstance(r, dict) and r.get("policy_sha256") == sha256 and r.get("seed") == job["seed"]
                    and r.get("episodes") == job["episodes"] and same_shift(r.get("shift"), job["shift"])):
                return "done"
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        pass
    return "fresh"


def flag_args(path: Path, table: str, values, own: set[str]) -> list[str]:
    """A study's table of further gnrel flags (`[train]`, `[faults]`) as arguments: values
    numbers, strings, booleans (a switch) or lists of numbers; none of the driver's own flags."""
    if not isinstance(values, dict):
        raise StudyError(f"{path}: [{table}] must be a table of gnrel {table} flags")
    extra: list[str] = []
    for key, value in values.items():
        scalar = (bool, int, float, str)
        if not (isinstance(value, scalar) or (isinstance(value, list) and all(isinstance(v, scalar) and not isinstance(v, bool) for v in value))):
            raise StudyError(f"{path}: [{table}] {key} = {value!r}: a flag's value is a number, a string, a boolean or a list of numbers")
        if isinstance(value, float) and not math.isfinite(value):
            raise StudyError(f"{path}: [{table}] {key} = {value!r} is not a finite number")
        flag = key.replace("_", "-")
        if flag in own:
            raise StudyError(f"{path}: [{table}] may not set {flag} (the study sets it)")
        if isinstance(value, bool):
            if value:
                extra.append(f"--{flag}")
        else:
            extra += [f"--{flag}", ",".join(map(str, value)) if isinstance(value, list) else str(value)]
    return extra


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


def run_job(gnrel: str, study_dir: str, job: dict, steps: int, submitted: float, sha256: str | None = None) -> dict:
    """The body of one Ray task: runs (or resumes) one `gnrel train` job to completion, or runs one
    `gnrel faults` job of a sweep study (`sha256`: its blob's) unless its report is there."""
    started = time.time()
    run = Path(study_dir) / job["out"]
    sweep = sha256 is not None
    state = sweep_state(run, job, sha256) if sweep else job_state(run, steps)
    if state == "done":
        return {"job": job["out"], "status": "done", "returncode": 0, "queued_s": started - submitted, "train_s": 0.0,
                "start_time": started, "end_time": time.time()}
    run.parent.mkdir(parents=True, exist_ok=True)
    # A directory without a checkpoint holds at most a run that died before its first one (or a
    # sweep that died before its report).
    args = job["args"] + (["--resume"] if state == "resume" else ["--force"])
    with open(run.parent / f"{run.name}.log", "ab") as log:
        log.write(f"\n# {time.strftime('%Y-%m-%d %H:%M:%S')} {state}: gnrel {' '.join(args)} --out {run}\n".encode())
        log.flush()
        proc = subprocess.run([gnrel, *args, "--out", str(run)], stdout=log, stderr=log, preexec_fn=_die_with_parent)
    ended = time.time()
    status = "finished" if proc.returncode == 0 else f"failed ({proc.returncode})"
    return {"job": job["out"], "status": status, "returncode": proc.returncode, "queued_s": started - submitted, "train_s": ended - started,
            "started": state, "start_time": started, "end_time": ended}


def snapshot_policies(out: Path, spec: dict, plan: dict) -> dict[str, str]:
    """A sweep study's own copies of its policies (`out/policies/LABEL.gnrl`, written whole), their
    sources and SHA-256 in the plan; returns each label's SHA-256 (of the copy, which the jobs read)."""
    (out / "policies").mkdir(exist_ok=True)
    sources, shas = [], {}
    for label, src in zip(spec["labels"], spec["policies"]):
        snapshot = out / "policies" / f"{label}.gnrl"
        source = Path(src).read_bytes()
        if not snapshot.is_file():
            tmp = out / "policies" / f".tmp-{label}.gnrl"
            tmp.write_bytes(source)
            os.replace(tmp, snapshot)
        elif snapshot.read_bytes() != source:
            print(f"note: {src} changed since the study started; its jobs go on from the study's copy {snapshot}", flush=True)
        shas[label] = hashlib.sha256(snapshot.read_bytes()).hexdigest()
        sources.append({"label": label, "path": src, "sha256": shas[label]})
    plan["policy_sources"] = sources
    return shas


def fmt_time(s: float) -> str:
    s = int(s)
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def run(args: argparse.Namespace) -> int:
    try:
        import ray
    except ImportError:
        raise StudyError("Ray is not installed in this Python: run scripts/setup.sh --with-ray (and this driver with .venv/bin/python)") from None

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
    sweep = spec.get("kind") == "sweep"
    shas = snapshot_policies(out, spec, plan) if sweep else {}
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

    steps = spec.get("steps", 0)

    def state(j) -> str:
        return sweep_state(out / j.out, asdict(j), shas[j.policy]) if sweep else job_state(out / j.out, steps)

    todo = [j for j in jobs if state(j) != "done"]
    print(f"study {spec['name']}: {len(jobs)} jobs, {len(jobs) - len(todo)} already done, {len(todo)} to run", flush=True)
    if not todo:
        return 0
    init = {"address": args.address} if args.address else {"num_cpus": args.cpus}
    t_init = time.time()
    ray.init(**init, include_dashboard=False, logging_level="ERROR", log_to_driver=False)
    ray_init_s = time.time() - t_init
    task = ray.remote(num_cpus=1, max_retries=0)(run_job)
    t0 = time.time()
    pending = {task.remote(str(gnrel), str(out), asdict(j), steps, time.time(), shas.get(getattr(j, "policy", ""))): j for j in todo}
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
        if isinstance(j, SweepJob):
            copy = out / "policies" / f"{j.policy}.gnrl"
            sha = hashlib.sha256(copy.read_bytes()).hexdigest() if copy.is_file() else ""
            state = sweep_state(out / j.out, asdict(j), sha)
        else:
            state = job_state(out / j.out, spec["steps"])
        print(f"{state:>6}  gnrel {' '.join(j.args)} --out {out / j.out}")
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
