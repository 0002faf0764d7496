"""`lmpgran run`, `resume`, `extend`, `deck` and `demo`: scenes to decks to runs.

A scene is ``plane-shear`` (with flags), a Table 1 preset such as ``psg-60-a`` (``--quick`` for
its scaled-down variant; see ``lmpgran presets``), or a scene TOML file of any ``kind``.
"""
from __future__ import annotations

import dataclasses
import hashlib
import os
import time
import warnings
from pathlib import Path

from ..checks import integer_text, positive_text
from ..simulate.decks import render_deck
from ..simulate.kinds import scene_kind
from ..simulate.engine import CHECKPOINT_SECONDS, extend, latest_checkpoint, resume, run
from ..simulate.lifecycle import at_length
from ..identity import scene_key
from .. import fmt
from ..errors import InputError, LmpgranWarning
from ..scenes.presets import PRESETS, TABLE_1, preset
from ..rundir import SCENE_FILE, RunDir
from . import add_ranks, output_path
from .estimates import announce, check_ranks, duration
from .helptext import material_help, scene_help
from ..scenes import SCENES, Material, PlaneShear, Scene, load_scene
from ..study.cost import check_size, measured_rate, run_cost

# CLI flag -> (scene field, type). Material flags go into the Material.
SCENE_FLAGS = {
    "grains": ("grains", int),
    "I": ("inertial_number", float),
    "shear_rate": ("shear_rate", float),
    "pressure": ("pressure", float),
    "strain": ("strain", float),
    "transient": ("transient_strain", float),
    "thermo_strain": ("thermo_strain", float),
    "dump_strain": ("dump_strain", float),
    "contact_strain": ("contact_strain", float),
    "analysis_strain": ("analysis_strain", float),
    "analysis_grains": ("analysis_grains", int),
    "checkpoint_strain": ("checkpoint_strain", float),
    "seed": ("seed", int),
    "dt_fraction": ("dt_fraction", float),
}
# Run to a precision: a relative standard error ("0.5%" or 0.005) of mu (plane shear) or of I in
# a wall flow's flowing core (a preset), up to the cap of the scene's length.
PRECISION_FLAGS = {
    "precision": ("target_error", str),
    "max_strain": ("max_strain", float),
    "max_time": ("max_time", float),
}
MATERIAL_FLAGS = {
    "E": ("youngs_modulus", float),
    "restitution": ("restitution", float),
    "friction": ("friction", float),
    "polydispersity": ("polydispersity", float),
}


def _convert(flag: str, text: str, kind: type):
    try:
        return kind(text)
    except ValueError:
        what = "an integer" if kind is int else "a number"
        raise InputError(f"--{flag.replace('_', '-')}: expected {what}, got {text!r}") from None


def _add_scene_arguments(p, optional: bool = False) -> None:
    p.add_argument("scene", nargs="?" if optional else None,
                   help="'plane-shear', a Table 1 preset (see 'lmpgran presets'), or a scene TOML file")
    p.add_argument("--quick", action="store_true",
                   help="with a preset: its scaled-down variant (H = 20d, shorter run)")
    g = p.add_argument_group("plane shear")
    for flag in SCENE_FLAGS:
        g.add_argument(f"--{flag.replace('_', '-')}", dest=flag, metavar="X", help=scene_help(SCENE_FLAGS[flag][0]))
    a = p.add_argument_group("run to a precision (plane shear, or a preset)")
    for flag in PRECISION_FLAGS:
        a.add_argument(f"--{flag.replace('_', '-')}", dest=flag, metavar="X", help=scene_help(PRECISION_FLAGS[flag][0]))
    m = p.add_argument_group("material")
    for flag in MATERIAL_FLAGS:
        m.add_argument(f"--{flag.replace('_', '-')}", dest=flag, metavar="X", help=material_help(MATERIAL_FLAGS[flag][0]))
    p.add_argument("--deck-command", dest="deck_command", action="append", metavar="CMD",
                   help="an extra LAMMPS command for the deck (repeatable; e.g. \"compute rdf all rdf 50\"): "
                        "added to the scene's extra_commands, so part of its identity (see docs/extending.md)")


def scene_from_args(args) -> Scene:
    """The scene of the command line, with its ``--deck-command`` lines after the scene's own
    extra commands (of any scene: flags, preset or file)."""
    scene = _scene_of_args(args)
    extra = getattr(args, "deck_command", None) or []
    return dataclasses.replace(scene, extra_commands=(*scene.extra_commands, *extra)) if extra else scene


def _precision_fields(args, cls) -> dict:
    """The run-to-a-precision fields of the command line, for a scene of class ``cls``."""
    names = {f.name for f in dataclasses.fields(cls)}
    out = {}
    for flag, (name, kind) in PRECISION_FLAGS.items():
        value = getattr(args, flag)
        if value is None:
            continue
        if name not in names:
            raise InputError(f"--{flag.replace('_', '-')}: not for {cls.kind} scenes; their cap is "
                             f"--max-{cls.length_field}")
        out[name] = _convert(flag, value, kind)
    return out


def _scene_of_args(args) -> Scene:
    given = {f: getattr(args, f) for f in SCENE_FLAGS if getattr(args, f) is not None}
    material = {f: getattr(args, f) for f in MATERIAL_FLAGS if getattr(args, f) is not None}
    if args.quick and args.scene not in PRESETS:
        raise InputError(f"--quick: only for Table 1 presets ({', '.join(PRESETS)}), not {args.scene!r}")
    if args.scene in PRESETS:
        if given or material:
            raise InputError(f"scene: flags cannot be combined with the preset {args.scene} (but "
                             "--precision and --max-time); write a scene file instead")
        return preset(args.scene, quick=args.quick, **_precision_fields(args, SCENES[TABLE_1[args.scene].geometry]))
    if args.scene == PlaneShear.kind:
        fields = {SCENE_FLAGS[f][0]: _convert(f, v, SCENE_FLAGS[f][1]) for f, v in given.items()}
        mat = {MATERIAL_FLAGS[f][0]: _convert(f, v, MATERIAL_FLAGS[f][1]) for f, v in material.items()}
        return PlaneShear(material=Material(**mat), **fields, **_precision_fields(args, PlaneShear))
    if args.scene.endswith(".toml"):
        if given or material or any(getattr(args, f) is not None for f in PRECISION_FLAGS):
            raise InputError("scene: flags cannot be combined with a scene file; edit the file instead")
        return load_scene(args.scene)
    raise InputError(f"scene: unknown scene {args.scene!r}; allowed: plane-shear, a preset "
                     f"({', '.join(PRESETS)}), or a .toml scene file")


def default_run_directory(scene: Scene) -> Path:
    """runs/<kind>-<state point>-<hash of all parameters>: one directory per scene.

    The state point is the kind's label: I and N for plane shear, H for the wall flows.
    """
    return Path("runs") / f"{scene.kind}-{scene_kind(scene).label(scene)}-{scene_key(scene, length=8)}"


def describe(scene: Scene) -> str:
    """One line saying what will run."""
    return scene_kind(scene).describe(scene)


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="run a scene or preset in-process (serial or MPI) and print its steady results",
                              description="Checkpoints go to the run directory on the scene's interval and every "
                                          "--checkpoint-seconds; SIGUSR1 writes one and stops (exit status 75). "
                                          "The estimated cost is printed first. Units: grain diameter d, "
                                          "density rho and pressure P are 1.")
    _add_scene_arguments(p, optional=True)
    p.add_argument("--out", type=output_path, help="run directory (default: runs/<scene>-<state>-<hash>)")
    p.add_argument("--replica", type=int, metavar="K", default=0,
                   help="independent replica K: a seed derived from --seed and K (default: 0, the seed "
                        "itself; the same scene and seed repeat a run exactly)")
    p.add_argument("--yes", action="store_true", help="run even when the estimate is over an hour")
    _add_run_options(p)
    _add_large(p)
    p.set_defaults(func=_run)

    r = subparsers.add_parser("resume", help="continue an unfinished run from its last checkpoint "
                                             "(the estimated cost of what is left is printed first)")
    r.add_argument("workdir", type=Path)
    _add_run_options(r)
    r.set_defaults(func=_resume)

    e = subparsers.add_parser("extend", help="continue a finished run to a longer strain (or time), "
                                             "from its final checkpoint; results are recomputed")
    e.add_argument("workdir", type=Path)
    e.add_argument("--strain", metavar="S", help="the new total strain, plane shear [strain]")
    e.add_argument("--time", metavar="T", help="the new total time, wall scenes [d sqrt(rho/P)]")
    e.add_argument("--yes", action="store_true", help="extend even when the estimate is over an hour")
    _add_run_options(e)
    e.set_defaults(func=_extend)

    d = subparsers.add_parser("deck", help="write the standalone LAMMPS deck of a scene (runs nothing)")
    _add_scene_arguments(d)
    d.add_argument("--out", type=output_path, help="directory for deck.lmp and packing.data")
    d.add_argument("--stdout", action="store_true", help="print the deck instead (no packing; default: off)")
    _add_large(d)
    d.set_defaults(func=_deck)

    demo = subparsers.add_parser("demo", help="a small plane-shear sweep that prints mu(I) (its estimated time is printed first)")
    demo.add_argument("--out", type=output_path, default=Path("runs/demo"),
                      help="directory of the demo's runs; finished ones are reused (default: runs/demo)")
    demo.add_argument("--no-progress", action="store_true", help="no progress bar (default: shown)")
    demo.set_defaults(func=_demo)


def _add_large(p) -> None:
    p.add_argument("--large", action="store_true",
                   help="run a scene above the size check of 5,000,000 atoms or this machine's memory "
                        "(default: refused, with its memory and time)")


def _add_run_options(p) -> None:
    add_ranks(p)
    p.add_argument("--checkpoint-seconds", default=str(CHECKPOINT_SECONDS), metavar="S",
                   help=f"also checkpoint every S seconds of wall time [s] (default: {CHECKPOINT_SECONDS:g})")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (default: shown)")


def _checkpoint_seconds(text: str) -> float:
    return positive_text("--checkpoint-seconds", text)


def _ranks(text: str) -> int:
    return integer_text("--ranks", text)


def _run(args) -> int:
    if args.scene is None:
        raise InputError("scene: give a scene ('plane-shear', a preset or a .toml file); "
                         "an unfinished run continues with 'lmpgran resume DIR'")
    scene = replica(scene_from_args(args), args.replica)
    ranks = _ranks(args.ranks)
    seconds = _checkpoint_seconds(args.checkpoint_seconds)
    check_size(scene, ranks=ranks, large=args.large)
    workdir = args.out or default_run_directory(scene)
    print(f"{describe(scene)} -> {workdir}")
    announce(scene, workdir, ranks=ranks, yes=args.yes)
    result = run(scene, workdir, progress=not args.no_progress, ranks=ranks, checkpoint_seconds=seconds)
    print_summary(result)
    return 0


def print_summary(result) -> None:
    """A result's summary on stdout; its warning lines go to the one warning channel (stderr)."""
    for line in result.summary().splitlines():
        if line.startswith("WARNING: "):
            warnings.warn(line.removeprefix("WARNING: "), LmpgranWarning, stacklevel=2)
        else:
            print(line)


def replica(scene: Scene, k: int) -> Scene:
    """Replica ``k`` of ``scene``: the same scene with a seed derived from its seed and ``k``
    (k = 0 is the scene itself). Replicas are independent runs of one state point."""
    if isinstance(k, bool) or not isinstance(k, int) or k < 0:
        raise InputError(f"--replica: must be an integer >= 0, got {k!r}")
    if k == 0:
        return scene
    digest = hashlib.sha256(f"lmpgran replica {scene.seed} {k}".encode()).digest()
    seed = 1 + int.from_bytes(digest[:4], "big") % (2**31 - 2)  # LAMMPS seeds: 1 .. 2^31 - 1
    return dataclasses.replace(scene, seed=seed)


def _resume(args) -> int:
    ranks, seconds = _ranks(args.ranks), _checkpoint_seconds(args.checkpoint_seconds)
    check_ranks(ranks)
    if not (args.workdir / SCENE_FILE).exists():
        raise InputError(f"workdir: {args.workdir} is not an lmpgran run directory (no {SCENE_FILE})")
    rundir = RunDir(args.workdir)
    if not rundir.holds_run():  # a finished one is only read back
        scene = rundir.scene()
        found = latest_checkpoint(rundir, scene=scene)  # the one the resume continues from
        announce(scene, rundir.path, ranks=ranks, yes=True, steps=max(scene.steps - (found[1] if found else 0), 0))
    result = resume(args.workdir, progress=not args.no_progress, ranks=ranks, checkpoint_seconds=seconds)
    print_summary(result)
    return 0


def _extend(args) -> int:
    ranks, seconds = _ranks(args.ranks), _checkpoint_seconds(args.checkpoint_seconds)
    check_ranks(ranks)
    lengths = {f: _convert(f, getattr(args, f), float) for f in ("strain", "time") if getattr(args, f) is not None}
    if not (args.workdir / SCENE_FILE).exists():
        raise InputError(f"workdir: {args.workdir} is not an lmpgran run directory (no {SCENE_FILE})")
    rundir = RunDir(args.workdir)
    scene = rundir.scene()
    if rundir.holds_run() and set(lengths) == {scene.length_field} and lengths[scene.length_field] > scene.progress_total:
        longer = at_length(scene, lengths[scene.length_field])  # the checks of a bad length are extend's
        announce(longer, rundir.path, ranks=ranks, yes=args.yes, steps=longer.steps - scene.steps)
    result = extend(args.workdir, **lengths, progress=not args.no_progress, ranks=ranks, checkpoint_seconds=seconds)
    print_summary(result)
    return 0


def _deck(args) -> int:
    from ..simulate.engine import prepare_run_directory

    scene = scene_from_args(args)
    if args.stdout:
        print(render_deck(scene).text, end="")
        return 0
    check_size(scene, large=args.large)
    workdir = args.out or default_run_directory(scene)
    with RunDir(workdir).lock():  # never into a directory that a run is writing
        prepare_run_directory(scene, workdir)
    print(f"wrote {workdir}/deck.lmp (run it there with: lmp -in deck.lmp)")
    return 0


#: The demo's sweep: (I, strain), 1000 grains, long enough for every error bar to rest on at least
#: 20 independent samples. φ decorrelates over a strain of about 0.3 at I = 0.025 and 0.05 and
#: 0.5-0.65 at I = 0.1 (measured: strain 10 gave n_eff(φ) = 32, 37 and 15, strain 16 at I = 0.1
#: gave 21; strains 5, 4, 3 at I = 0.1, 0.04, 0.015 gave 18, 9 and 6). I >= 0.025 keeps the cost,
#: which goes as strain / I, near two and a half minutes on 2 cores.
DEMO_SWEEP = [(0.1, 24.0), (0.05, 10.0), (0.025, 10.0)]
DEMO_GRAINS = 1000


def _demo(args) -> int:
    import numpy as np

    print(f"lmpgran demo: plane shear of {DEMO_GRAINS} discs (E = 1000 P, e = 0.5, mu_g = 0.5, +-20%),")
    print("Lees-Edwards boundaries at fixed Pyy = P, steady values after the transients of mu, phi, Pxx and Pyy.")
    print(f"Runs go to {args.out}; finished ones are reused, not rerun.\n")
    ranks = min(2, os.cpu_count() or 1)  # MPI over the cores a laptop or CI machine has
    scenes = [PlaneShear(grains=DEMO_GRAINS, inertial_number=i, strain=s) for i, s in DEMO_SWEEP]
    todo = [sc for sc, (i, _) in zip(scenes, DEMO_SWEEP) if not RunDir(args.out / f"I{i:g}").is_complete()]
    rate, _ = measured_rate(args.out, kind=PlaneShear.kind)
    wall = sum(run_cost(sc, ranks=ranks, rate=rate)["wall_seconds"] for sc in todo)
    print(f"estimate: about {duration(wall)} of simulation for the {len(todo)} run(s) not done yet, on "
          f"{ranks} rank(s), plus the packing and start-up (179 s in all, measured on 2 cores)\n")
    started = time.perf_counter()
    rows = []
    for inertial, strain in DEMO_SWEEP:
        scene = PlaneShear(grains=DEMO_GRAINS, inertial_number=inertial, strain=strain)
        result = run(scene, args.out / f"I{inertial:g}", progress=not args.no_progress, resume=True,
                     ranks=ranks)
        rows.append(result)
    cells = [[f"{r.inertial_number.mean:.4f}", fmt.estimate(r.mu.mean, r.mu.error),
              fmt.estimate(r.phi.mean, r.phi.error), f"{r.mu.n_eff:.0f}", f"{r.record['wall_seconds']:.1f}",
              f"{r.record['atom_steps_per_second']:.3g}"] for r in rows]
    header = ["I", "mu", "phi", "n_eff(mu)", "wall s", "atom-steps/s"]
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(header)]
    print("\n" + "  ".join(h.rjust(w) for h, w in zip(header, widths)))
    for row in cells:
        print("  ".join(c.rjust(w) for c, w in zip(row, widths)))
    inertial = np.array([r.inertial_number.mean for r in rows])
    mu = np.array([r.mu.mean for r in rows])
    mu_err = np.array([r.mu.error for r in rows])
    steady = np.isfinite(mu) & np.isfinite(mu_err) & (mu_err > 0)
    if steady.sum() < 3:  # a line through two points has no error bar
        print(f"\nlinear fit mu = mu0 + b I: not determined ({int(steady.sum())} of {len(rows)} runs reached a "
              "steady state; run them longer)")
    else:
        # Weighted by the runs' own error bars; the covariance from those errors, not from the scatter.
        (b, mu0), cov = np.polyfit(inertial[steady], mu[steady], 1, w=1 / mu_err[steady], cov="unscaled")
        b_err, mu0_err = np.sqrt(np.diag(cov))
        print(f"\nlinear fit mu = mu0 + b I: mu0 = {fmt.estimate(mu0, mu0_err)}, b = {fmt.estimate(b, b_err)}   "
              "(paper: mu0 = 0.26, b = 1.1)")
    print(f"total wall time {time.perf_counter() - started:.0f} s; runs in {args.out}")
    return 0
