"""The benchmark's episodes and its directory: a manifest (the episode list) and one result per episode.

``runs/bench-<id>/manifest.json`` names every episode once, by its key ``planner/object/seed``;
the episode's directory ``runs/bench-<id>/<episode_id>/`` holds its ``result.json`` (written
atomically by the executive, or by the coordinator from the executive's reply when the executive
runs on another machine) and its ``episode.rrd``. An episode is done exactly when its result file
reads back; a directory without one is an interrupted episode, cleared and run again. The result
files are therefore the whole state: a rerun of the same bench continues where it stopped,
never runs a finished episode again and never counts one twice.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path

from zgrasp.common.messages import EpisodeResult

MANIFEST_VERSION = 1
PAPER_OBJECTS = ("spray_bottle", "ikea_cup", "water_bottle", "oatmeal_box", "beer_bottle", "mayo_jar")


def episode_seed(bench_seed: int, object_name: str, pose_index: int) -> int:
    """The pose seed of episode ``pose_index`` of ``object_name``: a pure function of the bench seed,
    the object and the index (so every planner, and every bench with more poses, gets the same ones)."""
    return zlib.crc32(f"zgrasp-bench:{bench_seed}:{object_name}:{pose_index}".encode()) & 0x7FFFFFFF


def resolve_objects(spec: str, library: list[str], sim_params=None) -> list[str]:
    """Object names from a comma-separated spec (checked, order kept, no repeats). Each item is
    ``paper``, ``all`` (the library), ``procedural:<train|heldout>:<N>[:<start>]`` (N procedural
    objects of that split; ``household:...`` the same of the household family), a library or procedural
    name, a mesh file, or a directory of mesh files
    (each checked and registered with the sim by content hash: ``mesh-<hash>``)."""
    names: list[str] = []
    for item in (s.strip() for s in spec.split(",")):
        if item:
            names += _expand(item, library, sim_params)
    if not names:
        raise ValueError("no objects given")
    return list(dict.fromkeys(names))


def _expand(item: str, library: list[str], sim_params) -> list[str]:
    from zgrasp.services.sim import mesh_object, procedural

    if item == "all":
        return list(library)
    if item == "paper":
        return list(PAPER_OBJECTS)
    if item.startswith(("procedural:", "household:")):
        return _procedural(item, procedural)
    if item in library or procedural.is_procedural(item) or mesh_object.is_mesh_name(item):
        return [item]
    if mesh_object.looks_like_mesh_path(item) or Path(item).is_dir():
        return _register_meshes(Path(item), sim_params, mesh_object)
    raise ValueError(f"unknown object {item}; the library has: {', '.join(library)} "
                     f"(or procedural:train:N, procedural:heldout:N, household:train:N, household:heldout:N, a mesh file "
                     f"or a directory of them)")


def _procedural(item: str, procedural) -> list[str]:
    parts = item.split(":")
    try:
        split, count, start = parts[1], int(parts[2]), int(parts[3]) if len(parts) > 3 else 0
        if len(parts) > 4 or count < 1 or start < 0:
            raise ValueError
        return procedural.procedural_names(split, count, start, "proc" if parts[0] == "procedural" else "house")
    except (IndexError, ValueError):
        raise ValueError(f"bad procedural objects {item!r}: use procedural:train:N or procedural:heldout:N[:START] "
                         f"(household:... for the household family; N >= 1)") from None


def _register_meshes(path: Path, sim_params, mesh_object) -> list[str]:
    from zgrasp.services.sim.params import load_sim_params

    params = sim_params or load_sim_params()
    files = sorted(p for p in path.iterdir() if p.suffix.lower() in mesh_object.MESH_SUFFIXES) if path.is_dir() else [path]
    if not files:
        raise ValueError(f"{path}: no mesh files ({', '.join(mesh_object.MESH_SUFFIXES)})")
    try:
        return [mesh_object.register_mesh_file(f, params) for f in files]
    except mesh_object.MeshError as e:
        raise ValueError(str(e)) from None


@dataclass(frozen=True)
class BenchEpisode:
    planner: str
    object: str
    pose_index: int
    seed: int

    @property
    def key(self) -> str:
        return f"{self.planner}/{self.object}/{self.seed}"

    @property
    def episode_id(self) -> str:
        return f"{self.planner}-{self.object}-p{self.pose_index:03d}-s{self.seed}"


def check_episode_counts(poses: int, max_views: int) -> None:
    """ValueError unless there is at least one pose and 1..5 views (the bench and the offline evaluator)."""
    if poses < 1 or not 1 <= max_views <= 5:
        raise ValueError("--poses must be >= 1 and --max-views 1..5")


def make_episodes(planners: list[str], objects: list[str], poses: int, bench_seed: int) -> list[BenchEpisode]:
    """Objects x poses for each planner; pose-major order so a partial bench covers every object."""
    return [BenchEpisode(p, o, i, episode_seed(bench_seed, o, i))
            for i in range(poses) for o in objects for p in planners]


@dataclass
class Manifest:
    bench_id: str
    planners: list[str]
    objects: list[str]
    poses: int
    seed: int
    max_views: int
    episodes: list[BenchEpisode]
    created: str = ""
    commands: list[str] | None = None
    version: int = MANIFEST_VERSION
    cameras: str = "survey"    # the first view: the executive's survey view, or "random" (a seeded one per episode)

    def to_json(self) -> str:
        d = asdict(self)
        d["episodes"] = [{**asdict(e), "key": e.key, "episode_id": e.episode_id} for e in self.episodes]
        return json.dumps(d, indent=1)

    @classmethod
    def from_json(cls, text: str) -> "Manifest":
        d = json.loads(text)
        if d.get("version") != MANIFEST_VERSION:
            raise ValueError(f"manifest version {d.get('version')} (this grasp bench reads {MANIFEST_VERSION})")
        d["episodes"] = [BenchEpisode(e["planner"], e["object"], e["pose_index"], e["seed"]) for e in d["episodes"]]
        return cls(**d)

    def same_episodes(self, other: "Manifest") -> bool:
        return ([e.key for e in self.episodes] == [e.key for e in other.episodes] and self.max_views == other.max_views
                and self.cameras == other.cameras)


class BenchDir:
    """``runs/bench-<id>/``: the manifest, each episode's directory, the logs and the report."""

    def __init__(self, runs_dir: str | Path, bench_id: str):
        self.bench_id = bench_id
        self.path = Path(runs_dir).resolve() / f"bench-{bench_id}"
        self.manifest_path = self.path / "manifest.json"

    def exists(self) -> bool:
        return self.manifest_path.exists()

    def read_manifest(self) -> Manifest:
        return Manifest.from_json(self.manifest_path.read_text())

    def write_manifest(self, manifest: Manifest) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write(self.manifest_path, manifest.to_json())

    def episode_dir(self, ep: BenchEpisode) -> Path:
        return self.path / ep.episode_id

    def result_path(self, ep: BenchEpisode) -> Path:
        return self.episode_dir(ep) / "result.json"

    def read_result(self, ep: BenchEpisode) -> EpisodeResult | None:
        """The episode's result, or None when it has none (not run, or interrupted)."""
        try:
            return EpisodeResult(**json.loads(self.result_path(ep).read_text()))
        except (OSError, ValueError, TypeError):
            return None

    def results(self, manifest: Manifest) -> dict[str, EpisodeResult]:
        """``{key: result}`` for every finished episode of the manifest (each key at most once)."""
        out = {}
        for ep in manifest.episodes:
            r = self.read_result(ep)
            if r is not None:
                out[ep.key] = r
        return out

    def pending(self, manifest: Manifest) -> list[BenchEpisode]:
        return [ep for ep in manifest.episodes if self.read_result(ep) is None]

    def clear_partial(self, ep: BenchEpisode) -> bool:
        """Remove what an interrupted run of ``ep`` left (recording parts, no result). True if anything was."""
        d = self.episode_dir(ep)
        if d.exists() and self.read_result(ep) is None:
            shutil.rmtree(d, ignore_errors=True)
            return True
        return False

    def write_result(self, ep: BenchEpisode, result: EpisodeResult) -> None:
        """Write ``result.json`` for ``ep`` when the executive did not (it ran on another machine)."""
        self.episode_dir(ep).mkdir(parents=True, exist_ok=True)
        atomic_write(self.result_path(ep), json.dumps(result.header_fields(), indent=2))


def atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    tmp.replace(path)


def new_bench_id() -> str:
    return time.strftime("%Y%m%d-%H%M%S")
