"""Contact physics of the deck's own contact law, measured in tiny real LAMMPS runs."""
import math

import numpy as np
import pytest

from lmpgran.lammps_env import lammps_module
from lmpgran.scenes import Material

from _lammps import contact_commands, disc_box

pytestmark = pytest.mark.lammps


def _two_discs(d1, d2, *, offset=0.0, speed=0.2, material=Material(), steps=4000):
    """Two discs approach along x with relative speed ``speed``; ``offset`` is the impact
    parameter along y. Returns per-disc (velocity, omega) before/after and the contact time."""
    lammps = lammps_module()
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    dt = 0.02 * material.collision_time(min(d1, d2), min(d1, d2))
    gap = 0.5 * (d1 + d2) + 0.01
    try:
        lmp.commands_string(disc_box(-20, 20, -20, 20) + f"""
create_atoms 1 single {-gap / 2} 0 0
create_atoms 1 single {gap / 2} {offset} 0
set atom 1 diameter {d1}
set atom 2 diameter {d2}
{contact_commands(material, dt)}
velocity all set 0 0 0
set atom 1 vx {speed / 2}
set atom 2 vx {-speed / 2}
""")
        rmass = np.array(lmp.numpy.extract_atom("rmass")[:2])
        radius = np.array(lmp.numpy.extract_atom("radius")[:2])
        touching = 0
        for _ in range(steps // 10):
            lmp.command("run 10 pre no post no")
            ids = lmp.numpy.extract_atom("id")[:2]
            x = np.array(lmp.numpy.extract_atom("x")[:2, :2])[np.argsort(ids)]
            dist = np.linalg.norm(x[1] - x[0])
            touching += 10 * (dist < 0.5 * (d1 + d2))
        order = np.argsort(lmp.numpy.extract_atom("id")[:2])
        v = np.array(lmp.numpy.extract_atom("v")[:2, :2])[order]
        omega = np.array(lmp.numpy.extract_atom("omega")[:2, 2])[order]
        return dict(v=v, omega=omega, rmass=rmass[order], radius=radius[order],
                    contact_time=touching * dt, dt=dt)
    finally:
        lmp.close()


@pytest.mark.parametrize("d1,d2", [(0.8, 0.8), (0.8, 1.2), (1.2, 1.2)])
def test_restitution_is_exact_for_every_pair_size(d1, d2):
    out = _two_discs(d1, d2, speed=0.2)
    relative_after = out["v"][1, 0] - out["v"][0, 0]
    e = relative_after / 0.2
    assert e == pytest.approx(0.5, abs=0.01)


@pytest.mark.parametrize("d1,d2", [(0.8, 0.8), (1.2, 1.2)])
def test_collision_time_matches_linear_spring_theory(d1, d2):
    material = Material()
    out = _two_discs(d1, d2, speed=0.2, material=material)
    expected = material.collision_time(d1, d2)
    # Contact time counted in blocks of 10 steps, each 0.02 t_c of the smaller disc.
    assert out["contact_time"] == pytest.approx(expected, abs=10 * out["dt"] + 0.02 * expected)


def test_disc_mass_is_rho_pi_r_squared():
    out = _two_discs(0.8, 1.2, steps=10)
    assert out["rmass"] == pytest.approx(np.pi * out["radius"] ** 2)


def test_disc_inertia_is_half_m_r_squared():
    # A glancing frictional impact: the tangential impulse J changes v_t by J/m and omega by
    # J r / I, so m r^2 / I = r |d omega| / |d v_t| = 2 for a disc (5/2 for a sphere).
    out = _two_discs(1.0, 1.0, offset=0.6, speed=0.4)
    v, omega, r = out["v"], out["omega"], out["radius"]
    assert np.abs(omega).min() > 1e-3, "the impact transferred no spin"
    # Tangential direction of the contact is y at impact (centres offset by 0.6 in y, ~0.8 in x);
    # use the momentum-conserving impulse on each disc projected on the contact tangent.
    n = np.array([math.sqrt(1 - 0.6**2), 0.6])
    t = np.array([-n[1], n[0]])
    dv_t = (v - np.array([[0.2, 0.0], [-0.2, 0.0]])) @ t
    ratio = r * np.abs(omega) / np.abs(dv_t)
    assert ratio == pytest.approx([2.0, 2.0], rel=0.03)


def test_hooke_history_restitution_scatters_with_pair_size():
    # Its damping is per unit mass, tuned for the mean pair: exact there, not for other sizes.
    law = Material(contact_law="hooke/history")
    e = {d: (lambda o: (o["v"][1, 0] - o["v"][0, 0]) / 0.2)(_two_discs(d, d, material=law))
         for d in (0.8, 1.0, 1.2)}
    assert e[1.0] == pytest.approx(0.5, abs=0.01)
    assert e[0.8] > 0.53 and e[1.2] < 0.47  # light pairs bounce more, heavy ones less
