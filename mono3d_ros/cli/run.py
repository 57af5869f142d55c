"""``mono3d run --config config/demo.yaml``: start the configured nodes, one process each.

One process per node (not one process with an executor): a node that crashes or hangs does not take the
others down, each gets its own GIL and core, and it is exactly how ``ros2 run`` / ``ros2 launch`` run them,
so what works here works on a robot.  Each node is started as its console script with
``--ros-args --params-file <file> -r from:=to -p name:=value``.  The format of the config file is
documented at the top of ``config/demo.yaml``.

SIGINT/SIGTERM are forwarded to every node as SIGINT (their clean shutdown), nodes still running after
``--stop-timeout`` seconds are killed.  The nodes run in their own sessions, so a Ctrl-C in a terminal
reaches them once, through this command; they also get SIGTERM if this command dies (Linux).
"""
from __future__ import annotations

import argparse
import ctypes
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import yaml

from mono3d_ros.bag.ros import stop_on_signals
from mono3d_ros.errors import UserError

DEFAULT_CONFIG = Path("config/demo.yaml")
_NODE_KEYS = {"executable", "params_file", "remap", "parameters", "bag", "enabled", "managed"}


@dataclass(frozen=True)
class NodeSpec:
    """One node to start: its name, console script and ROS arguments."""

    name: str
    executable: str
    params_file: Path | None = None
    remap: dict[str, str] = field(default_factory=dict)
    parameters: dict[str, Any] = field(default_factory=dict)
    bag: Path | None = None
    managed: bool = False

    def command(self) -> list[str]:
        """The console script with its ``--ros-args`` (``--managed``: the lifecycle variant)."""
        args = [executable_path(self.executable), *(["--managed"] if self.managed else []), "--ros-args"]
        if self.name != self.executable:
            args += ["-r", f"__node:={self.name}"]
        if self.params_file is not None:
            args += ["--params-file", str(self.params_file)]
        for source, target in self.remap.items():
            args += ["-r", f"{source}:={target}"]
        for name, value in self.parameters.items():
            args += ["-p", f"{name}:={_param_text(value)}"]
        return args


@dataclass(frozen=True)
class RunConfig:
    """A parsed ``demo.yaml``: the nodes and, for the demo, the bags and how long to replay them."""

    path: Path
    nodes: tuple[NodeSpec, ...]
    bag: Path | None
    optional_bags: tuple[Path, ...]
    duration_s: float | None


def _param_text(value: Any) -> str:
    """A parameter value as ROS parses ``-p name:=value`` (YAML)."""
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()


def executable_path(name: str) -> str:
    """The console script ``name``: next to this Python first (the venv), then on PATH."""
    local = Path(sys.executable).parent / name
    if local.exists():
        return str(local)
    found = shutil.which(name)
    if found is None:
        raise UserError(f"executable {name!r} not found (is mono3d_ros installed in this environment?)")
    return found


def load_config(path: str | Path, only: Sequence[str] = ()) -> RunConfig:
    """Parse and check a run config; ``only`` keeps the named nodes (all enabled ones when empty)."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise UserError(f"config file {path} not found (relative to the current directory)") from None
    except (OSError, yaml.YAMLError) as exc:
        raise UserError(f"cannot read config {path}: {str(exc).splitlines()[0]}") from None
    if not isinstance(data, dict) or not isinstance(data.get("nodes"), dict) or not data["nodes"]:
        raise UserError(f"config {path} needs a 'nodes:' mapping of node name -> settings")
    unknown = sorted(set(only) - set(data["nodes"]))
    if unknown:
        raise UserError(f"node {', '.join(unknown)} not in {path} (it has: {', '.join(data['nodes'])})")
    bag = Path(data["bag"]) if data.get("bag") else None
    nodes = []
    for name, entry in data["nodes"].items():
        entry = entry or {}
        if not isinstance(entry, dict) or set(entry) - _NODE_KEYS:
            bad = sorted(set(entry) - _NODE_KEYS) if isinstance(entry, dict) else entry
            raise UserError(f"{path}: node {name}: unknown setting(s) {bad}; expected {sorted(_NODE_KEYS)}")
        if (only and name not in only) or (not only and not entry.get("enabled", True)):
            continue
        params_file = None
        if entry.get("params_file"):
            params_file = (path.parent / entry["params_file"]).resolve()
            if not params_file.is_file():
                raise UserError(f"{path}: node {name}: params file {params_file} not found")
        nodes.append(NodeSpec(name=str(name), executable=str(entry.get("executable", name)),
                              params_file=params_file,
                              remap={str(k): str(v) for k, v in (entry.get("remap") or {}).items()},
                              parameters=dict(entry.get("parameters") or {}),
                              bag=Path(entry["bag"]) if entry.get("bag") else bag,
                              managed=bool(entry.get("managed", False))))
    duration = data.get("duration_s")
    return RunConfig(path=path, nodes=tuple(nodes), bag=bag,
                     optional_bags=tuple(Path(p) for p in data.get("optional_bags") or ()),
                     duration_s=float(duration) if duration is not None else None)


def die_with_parent() -> None:
    """In the child: get SIGTERM if the parent dies (Linux prctl PR_SET_PDEATHSIG); no-op elsewhere."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)
    except OSError:
        pass


class NodeProcesses:
    """The node processes of a config: ``start()``, ``exited()`` (newly ended ones), ``stop()``."""

    def __init__(self, specs: Sequence[NodeSpec], log_dir: Path | None = None) -> None:
        self.specs = list(specs)
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen] = {}
        self._reported: set[str] = set()

    def start(self) -> None:
        for spec in self.specs:
            out = None
            if self.log_dir is not None:
                self.log_dir.mkdir(parents=True, exist_ok=True)
                out = open(self.log_dir / f"{spec.name}.log", "w")  # noqa: SIM115 (closed with the process)
            self.procs[spec.name] = subprocess.Popen(
                spec.command(), stdout=out, stderr=subprocess.STDOUT if out else None,
                start_new_session=True, preexec_fn=die_with_parent)
            if out is not None:
                out.close()  # the child holds its own descriptor

    def exited(self) -> list[tuple[str, int]]:
        """Nodes that ended since the last call, with their exit status."""
        out = []
        for name, proc in self.procs.items():
            if name not in self._reported and proc.poll() is not None:
                self._reported.add(name)
                out.append((name, proc.returncode))
        return out

    def alive(self) -> list[str]:
        return [name for name, proc in self.procs.items() if proc.poll() is None]

    def stop(self, timeout_s: float = 10.0) -> dict[str, int]:
        """SIGINT every node, wait up to ``timeout_s``, kill what is left; exit status per node."""
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        for proc in self.procs.values():
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        return {name: proc.returncode for name, proc in self.procs.items()}

    def __enter__(self) -> "NodeProcesses":
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="run config (default: %(default)s)")
    parser.add_argument("--nodes", nargs="+", default=[], metavar="NAME", help="start only these nodes")
    parser.add_argument("--stop-timeout", type=float, default=10.0, metavar="S",
                        help="kill nodes still running S seconds after the stop signal")


def run(args: argparse.Namespace) -> int:
    config = load_config(args.config, args.nodes)
    if not config.nodes:
        raise UserError(f"no enabled nodes in {config.path}")
    with stop_on_signals() as stop:
        nodes = NodeProcesses(config.nodes)
        nodes.start()
        print(f"mono3d run: started {', '.join(f'{n} (pid {p.pid})' for n, p in nodes.procs.items())}; "
              "Ctrl-C stops them", flush=True)
        while not stop.wait(0.2):
            for name, code in nodes.exited():
                print(f"mono3d run: node {name} exited with status {code}; the others keep running",
                      file=sys.stderr, flush=True)
            if not nodes.alive():
                print("mono3d run: every node has exited", file=sys.stderr)
                return 1
        codes = nodes.stop(args.stop_timeout)
    bad = {name: code for name, code in codes.items() if code != 0}
    if bad:
        print(f"mono3d run: stopped; non-zero exit: {bad}", file=sys.stderr)
    else:
        print("mono3d run: stopped", flush=True)
    return 1 if bad else 0
