"""The contact network (Z, rattlers, fabric, P(f/<f>), contact stress) on packings with exact
answers, through the whole path: deck partial -> LAMMPS -> dump local -> reader -> analysis."""
import math
import shutil
from contextlib import chdir

import numpy as np
import pytest

import lmpgran
from lmpgran.analysis.contacts import (
    ContactNetwork,
    contact_stress,
    fabric_anisotropy,
    force_pdf,
    network,
    non_rattlers,
)
from lmpgran.simulate.decks import CONTACT_COLUMNS, contact_dump_commands, render_deck
from lmpgran.rundir import CONTACT_DUMP
from lmpgran.simulate.engine import resume, run
from lmpgran.errors import InputError
from lmpgran.rundir.dumps import DumpWarning, read_local_dump
from lmpgran.lammps_env import lammps_module
from lmpgran.scenes import Material, PlaneShear
from lmpgran.stats import estimate

from _dumps import frame_text
from _lammps import contact_commands, disc_box

#: Lattice spacing of unit discs: every nearest pair overlaps by 0.01 d.
SPACING = 0.99


def _lattice_run(workdir, positions, diameters, box, *, steps=2, spin=0.0, seed=0, material=Material()):
    """Discs at ``positions`` in a periodic ``box``, ``steps`` steps of the deck's own contact
    law, with the contact dump every step and a grain dump beside it. Returns the Universe,
    the contact dump and LAMMPS's virial pressure (xx, yy, xy) at the last step.

    With ``spin``, grains get random spins and are not integrated: the contacts' tangential
    history springs load while every velocity stays what the force computation saw (LAMMPS
    evaluates the dumped forces with the velocities at output time)."""
    lammps = lammps_module()
    with chdir(workdir):
        lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        try:
            lmp.commands_string(disc_box(0, box[0], 0, box[1]))
            for k, ((x, y), d) in enumerate(zip(positions, diameters), start=1):
                lmp.command(f"create_atoms 1 single {float(x)!r} {float(y)!r} 0")
                lmp.command(f"set atom {k} diameter {float(d)!r}")
            lmp.commands_string(contact_commands(material, 0.02 * material.smallest_collision_time))
            if spin:
                lmp.command("unfix integrate")
                for k, w in enumerate(np.random.default_rng(seed).uniform(-spin, spin, len(positions)), start=1):
                    lmp.command(f"set atom {k} omega 0 0 {float(w)!r}")
            lmp.commands_string(contact_dump_commands(1))
            # Full precision: the deck's %.9g rounds the branch vectors at 5e-10, which is all
            # that the exact tests below would see.
            lmp.command("dump_modify contacts format float %.17g")
            lmp.commands_string(f"""
dump grains all custom 1 dump.lammpstrj id type radius x y z ix iy iz vx vy vz omegaz
dump_modify grains sort id format float %.17g
compute virial all pressure NULL virial
thermo_style custom step c_virial[1] c_virial[2] c_virial[4]
thermo {steps}
run {steps}
""")
            virial = [lmp.extract_compute("virial", 0, 1)[k] for k in (0, 1, 3)]
        finally:
            lmp.close()
    return lmpgran.load(workdir / "dump.lammpstrj"), workdir / CONTACT_DUMP, virial


def _hexagonal(nx=6, ny=8):
    i, j = (a.ravel() for a in np.meshgrid(np.arange(nx), np.arange(ny)))
    r = np.column_stack([(i + 0.5 * (j % 2) + 0.25) * SPACING, (j + 0.5) * SPACING * math.sqrt(3) / 2])
    return r, (nx * SPACING, ny * SPACING * math.sqrt(3) / 2)


def _square(n=6):
    i, j = (a.ravel() for a in np.meshgrid(np.arange(n), np.arange(n)))
    return np.column_stack([i + 0.5, j + 0.5]) * SPACING, (n * SPACING, n * SPACING)


@pytest.mark.lammps
def test_hexagonal_packing_has_z_6_and_an_isotropic_fabric(tmp_path):
    r, box = _hexagonal()
    u, contacts, _ = _lattice_run(tmp_path, r, np.ones(len(r)), box)
    res = ContactNetwork(u.atoms, contacts).run().results
    frames = res.per_frame
    assert len(frames) == 3 and (frames.contacts == 3 * len(r)).all()
    assert (frames.Z == 6).all() and (frames.Z_nr == 6).all() and (frames.rattler_fraction == 0).all()
    assert np.abs(res.fabric - 0.5 * np.eye(2)).max() < 1e-12
    assert frames.anisotropy.max() < 1e-12
    # Every contact is loaded by the same overlap: f = k_n * 0.01 d, so P(f/<f>) is all at 1.
    assert res.mean_force.mean == pytest.approx(Material().normal_stiffness * (1 - SPACING), rel=1e-6)
    pdf = res.force_pdf
    at_one = (pdf.f - 1).abs() < 0.1  # the two bins either side of the edge at 1
    assert pdf["count"][at_one].sum() == pdf["count"].sum() == frames.contacts.sum()


@pytest.mark.lammps
def test_square_packing_has_z_4_and_an_isotropic_second_order_fabric(tmp_path):
    # Normals +-x and +-y in equal numbers: F = diag(1/2, 1/2) exactly, so a = 0 as for the
    # hexagonal lattice (the two differ only in the 4th-order fabric, <cos 4θ> = 1 here).
    r, box = _square()
    u, contacts, _ = _lattice_run(tmp_path, r, np.ones(len(r)), box)
    res = ContactNetwork(u.atoms, contacts).run().results
    assert (res.per_frame.Z == 4).all() and (res.per_frame.Z_nr == 4).all()
    assert np.abs(res.fabric - 0.5 * np.eye(2)).max() < 1e-12
    assert res.per_frame.anisotropy.max() < 1e-12


@pytest.mark.lammps
def test_shrunk_grains_are_the_only_rattlers(tmp_path):
    # Two non-adjacent grains of diameter 0.6 touch nobody (0.3 + 0.5 < 0.99): 2 rattlers;
    # each takes 4 of the 72 contacts, and their neighbours keep 3 contacts.
    r, box = _square()
    diameters = np.ones(len(r))
    diameters[[7, 27]] = 0.6
    u, contacts, _ = _lattice_run(tmp_path, r, diameters, box)
    res = ContactNetwork(u.atoms, contacts, width=SPACING).run().results
    assert (res.per_frame.contacts == 64).all()
    assert res.per_frame.Z.to_numpy() == pytest.approx(np.full(3, 128 / 36), abs=1e-14)
    assert res.per_frame.Z_nr.to_numpy() == pytest.approx(np.full(3, 128 / 34), abs=1e-14)
    assert res.per_frame.rattler_fraction.to_numpy() == pytest.approx(np.full(3, 2 / 36), abs=1e-14)
    # One strip per row. The rattlers sit in rows 1 and 4: there 5 grains with 18 contacts,
    # and the rows above and below lose one contact each. Row 1 has 8 horizontal and 10
    # vertical contact ends (a = 2/9 along y), row 0 has 12 and 11 (a = 2/23 along x).
    strips = res.per_strip
    assert strips["Z"] == pytest.approx(np.tile([23 / 6, 3, 23 / 6, 23 / 6, 3, 23 / 6], (3, 1)), abs=1e-14)
    assert strips["Z_nr"][:, [1, 4]] == pytest.approx(np.full((3, 2), 18 / 5), abs=1e-14)
    # At step 0 exactly; then the grains beside the holes, unbalanced, have moved by ~1e-9.
    assert strips["anisotropy"][0, :2] == pytest.approx([2 / 23, 2 / 9], abs=1e-12)
    assert strips["anisotropy"][:, :2] == pytest.approx(np.tile([2 / 23, 2 / 9], (3, 1)), abs=1e-8)
    assert strips["direction"][:, :2] == pytest.approx(np.tile([0.0, 90.0], (3, 1)), abs=1e-6)
    assert res.profile.Z.to_numpy() == pytest.approx(strips["Z"][0], abs=1e-14)
    assert res.profile.y.to_numpy() == pytest.approx((np.arange(6) + 0.5) * SPACING)


@pytest.mark.lammps
@pytest.mark.parametrize("law", ["granular", "hooke/history"])
def test_contact_stress_is_lammps_virial_pressure(tmp_path, law):
    # Spinning grains build tangential forces: the dumped normal and tangential forces and
    # branch vectors must add up to LAMMPS's own virial (which checks their signs).
    r, box = _hexagonal()
    r = r + np.random.default_rng(1).uniform(-0.02, 0.02, r.shape)
    u, contacts, virial = _lattice_run(tmp_path, r, np.ones(len(r)), box, steps=20, spin=2.0,
                                       material=Material(contact_law=law))
    res = ContactNetwork(u.atoms, contacts).run(start=20).results
    sigma = res.stress[-1]
    tangential = read_local_dump(contacts).frame(-1)
    assert np.abs(tangential["ftx"]).max() > 0.01  # friction is at work
    assert [sigma[0, 0], sigma[1, 1], sigma[0, 1]] == pytest.approx(virial, rel=1e-12, abs=1e-12)


def test_rattlers_are_removed_iteratively():
    # Triangle 0-1-2 holds; the chain 2-3-4 dangles; grain 5 touches nobody. Grain 4 (one
    # contact) goes first, which leaves 3 with one contact: it goes too. A single pass would
    # remove only 4 and 5.
    first, second = np.array([0, 1, 2, 2, 3]), np.array([1, 2, 0, 3, 4])
    kept, z = non_rattlers(first, second, 6, np.ones(6, dtype=bool))
    assert kept.tolist() == [True, True, True, False, False, False]
    assert z[:3].tolist() == [2, 2, 2]
    branch = np.tile([1.0, 0.0], (5, 1))
    net = network(first, second, branch, np.ones(5), np.zeros(6, dtype=np.int64), 1)
    assert net.Z[0] == pytest.approx(10 / 6) and net.Z_nr[0] == 2.0 and net.rattler_fraction[0] == 0.5
    # Grains outside the group (label -1, e.g. a wall) are never removed.
    wall = np.array([0, 0, 0, 0, -1, 0])
    assert network(first, second, branch, np.ones(5), wall, 1).Z_nr[0] == pytest.approx(9 / 4)


def test_fabric_anisotropy_and_direction_are_exact():
    # p contacts along theta and q along theta + 90 deg: F = diag(p, q)/(p + q) in the rotated
    # frame, so a = 2 (p - q)/(p + q) and the major direction is theta.
    p, q = 3, 1
    for theta in (0.0, 30.0, -60.0):
        t = math.radians(theta)
        u, v = [math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]
        branch = np.array([u] * p + [v] * q) * 0.97
        first, second = np.arange(0, 2 * (p + q), 2), np.arange(1, 2 * (p + q), 2)
        net = network(first, second, branch, np.ones(p + q), np.zeros(2 * (p + q), dtype=np.int64), 1)
        assert net.anisotropy[0] == pytest.approx(2 * (p - q) / (p + q), abs=1e-14)
        assert net.direction[0] == pytest.approx(theta, abs=1e-12)
    # The density E(θ) = [1 + a cos 2θ]/π has F_xx - F_yy = a/2: the anisotropy is its a.
    a = 0.4
    theta = np.linspace(0, math.pi, 200_001)
    density = (1 + a * np.cos(2 * theta)) / math.pi
    f = np.array([[np.trapezoid(density * c1 * c2, theta) for c2 in (np.cos(theta), np.sin(theta))]
                  for c1 in (np.cos(theta), np.sin(theta))])
    assert fabric_anisotropy(f)[0] == pytest.approx(a, abs=1e-9)


def test_force_pdf_of_a_uniform_set_is_exact():
    # f/<f> = (k - 1/2)/n * 2, k = 1..n: mean exactly 1, uniform on (0, 2), so P = 1/2 there.
    n = 600
    ratios = (np.arange(1, n + 1) - 0.5) / n * 2
    assert ratios.mean() == pytest.approx(1.0, abs=1e-15)
    pdf = force_pdf(ratios)
    width = np.diff(pdf.f).mean()
    assert pdf.pdf[pdf.f < 2].to_numpy() == pytest.approx(np.full(20, 0.5), abs=1e-12)
    assert (pdf.pdf[pdf.f > 2] == 0).all() and (pdf["count"][pdf.f < 2] == n // 20).all()
    assert (pdf.pdf * width).sum() == pytest.approx(1.0, abs=1e-12)
    assert (pdf.f * pdf.pdf * width).sum() == pytest.approx(1.0, abs=1e-12)


def test_force_pdf_of_exponential_forces():
    # The exponential tail of granular forces: P(x) = exp(-x). Each bin's count is binomial.
    x = np.random.default_rng(4).exponential(1.0, 40_000)
    pdf = force_pdf(x / x.mean())
    edges = np.linspace(0, 6, 61)
    expected = np.exp(-edges[:-1]) - np.exp(-edges[1:])  # bin probabilities
    sigma = np.sqrt(expected * (1 - expected) / len(x)) / 0.1
    z = (pdf.pdf - expected / 0.1) / sigma
    assert np.abs(z).max() < 4.5 and abs(np.mean(z**2) - 1) < 0.5


def test_contact_stress_of_one_pair():
    # Two discs along x pushing with f_n = 2, tangential force (0, 0.5) on i: σ = d ⊗ f / A.
    sigma = contact_stress(np.array([[0.9, 0.0]]), np.array([2.0]), np.array([[0.0, 0.5]]), 3.0)
    assert sigma == pytest.approx(np.array([[0.9 * 2, 0.9 * 0.5], [0, 0]]) / 3.0)


def test_local_dump_reader_skips_a_truncated_frame_and_checks_columns(tmp_path):
    header = ("ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ENTRIES\n{n}\nITEM: BOX BOUNDS pp pp pp\n"
              "0 4\n0 4\n-0.5 0.5\nITEM: ENTRIES a b\n")
    path = tmp_path / "local.dump"
    path.write_text(header.format(step=0, n=2) + "1 2 \n3 4 \n" + header.format(step=5, n=0)
                    + header.format(step=10, n=3) + "5 6 \n")
    with pytest.warns(DumpWarning, match="step 10"):
        dump = read_local_dump(path)
    assert dump.steps.tolist() == [0, 5] and dump.columns == ("a", "b")
    assert dump.frame(0)["b"].tolist() == [2.0, 4.0] and len(dump.at_step(5)["a"]) == 0
    assert dump.at_step(7) is None
    r, box = _square(3)
    (tmp_path / "g.dump").write_text(frame_text(0, r, np.zeros_like(r), (*box, 0.0)))
    u = lmpgran.load(tmp_path / "g.dump")
    with pytest.raises(InputError, match="no column"):
        ContactNetwork(u.atoms, dump)
    with pytest.raises(InputError, match="min_contacts"):
        ContactNetwork(u.atoms, dump, columns={"id1": "a", "id2": "b", "dist": "a", "dx": "a", "dy": "b",
                                               "fn": "a", "ftx": "a", "fty": "a"}, min_contacts=0)


@pytest.mark.lammps
def test_resumed_run_writes_each_contact_frame_once(tmp_path):
    scene = PlaneShear(grains=200, inertial_number=0.1, strain=1.0, transient_strain=0.2,
                       checkpoint_strain=0.3, contact_strain=0.1, seed=3)
    full = run(scene, tmp_path / "full", progress=False)
    cut = tmp_path / "cut"
    shutil.copytree(full.workdir, cut)
    for name in ("run.json", ".execute.json"):  # as if it died after its last checkpoint
        (cut / name).unlink()
    resumed = resume(cut, progress=False)
    a, b = read_local_dump(full.workdir / CONTACT_DUMP), read_local_dump(cut / CONTACT_DUMP)
    assert b.steps.tolist() == a.steps.tolist() == [k * scene.contact_every for k in range(len(a))]
    restart = scene.steps - resumed.record["steps_run"]
    for k in np.flatnonzero(a.steps < restart):  # before the restart, the very same contacts
        assert all(np.array_equal(a.frame(k)[c], b.frame(k)[c]) for c in CONTACT_COLUMNS)
    # The restart step's own frame (the run's final checkpoint is on one) is rewritten by the
    # resumed run, from its rebuilt neighbour lists: it is not compared here.


def test_scene_contact_strain_is_checked_and_keeps_old_hashes():
    with pytest.raises(InputError, match="contact_strain"):
        PlaneShear(grains=300, contact_strain=-0.1)
    assert "contact_strain" not in PlaneShear(grains=300).to_dict()
    scene = PlaneShear(grains=300, contact_strain=0.05)
    assert scene.to_dict()["contact_strain"] == 0.05
    deck = render_deck(scene)
    assert f"dump            contacts all local {scene.contact_every} {CONTACT_DUMP}" in deck.text
    assert "contacts" not in render_deck(PlaneShear(grains=300)).text.split("# ---- Output")[1]
    assert "append yes colname" in render_deck(scene, restart="checkpoint.a.restart").text


#: Plane shear at two inertial numbers, 300 grains, a steady strain of 1 after 0.5.
def _shear(tmp_path, inertial_number):
    scene = PlaneShear(grains=300, inertial_number=inertial_number, strain=1.5, transient_strain=0.5,
                       dump_strain=0.02, contact_strain=0.02, seed=5)
    return run(scene, tmp_path / f"I{inertial_number:g}", progress=False)


@pytest.mark.lammps
def test_plane_shear_contact_dump_is_a_standard_dump_local_and_z_falls_with_i(tmp_path):
    found = {}
    for inertial_number in (0.1, 0.02):
        result = _shear(tmp_path, inertial_number)
        workdir = result.workdir
        # The header items exactly as LAMMPS writes them, which OVITO's dump local reader parses.
        lines = (workdir / CONTACT_DUMP).read_text().splitlines()
        assert lines[0] == "ITEM: TIMESTEP" and lines[2] == "ITEM: NUMBER OF ENTRIES"
        assert lines[4] == "ITEM: BOX BOUNDS xy xz yz pp pp pp"
        assert lines[8] == "ITEM: ENTRIES " + " ".join(CONTACT_COLUMNS)
        assert len(lines[9].split()) == len(CONTACT_COLUMNS) and int(lines[3]) > 0
        u = lmpgran.load(workdir / "dump.lammpstrj")
        contacts = read_local_dump(workdir / CONTACT_DUMP)
        assert contacts.steps.tolist() == u.trajectory.steps.tolist()
        steady = int(0.5 / 0.02)
        res = ContactNetwork(u.atoms, contacts).run(start=steady).results
        assert res.missing_steps == [] and len(res.per_frame) == u.trajectory.n_frames - steady
        # Pooled P(f/<f>): the mean of f/<f> is 1 and the histogram (with what lies past its
        # last edge) integrates to 1.
        pdf = res.force_pdf
        assert (pdf.pdf * 0.1).sum() + res.force_outside == pytest.approx(1.0, abs=1e-12)
        assert (pdf.f * pdf.pdf * 0.1).sum() == pytest.approx(1.0, abs=0.02)  # bins of 0.1, tail past 6
        # The contact stress gives the thermo's mu = -Pxy/Pyy.
        mu = estimate(-res.stress[:, 0, 1] / res.stress[:, 1, 1], warn=False)
        thermo = result.mu
        assert abs(mu.mean - thermo.mean) < 3 * math.hypot(mu.error, thermo.error)
        assert -60 < res.direction.mean < -30  # contacts gather along the compression axis
        found[inertial_number] = res.Z
    slow, fast = found[0.02], found[0.1]
    assert slow.mean - fast.mean > 4 * math.hypot(slow.error, fast.error)
