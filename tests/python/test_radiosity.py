"""Radiosity: a hand-solved two-patch balance, energy conservation in a closed box, bad input,
point-light emission, and `hitscan render --mode radiosity`."""

import numpy as np
import pytest
from PIL import Image

import hitscan
from hitscan.radiometry import radiosity
from hitscan.radiometry import viewfactor_cases as cases
from hitscan.radiometry.viewfactor import grid_patches
from hitscan.cli import main
from hitscan.render.renderer import render


@pytest.mark.parametrize("method", radiosity.METHODS)
def test_two_patches_by_hand(method):
    """B1 = E1 + r1 f B2 and B2 = r2 g B1 give B1 = E1 / (1 - r1 r2 f g), B2 = r2 g B1."""
    f, g, r1, r2 = 0.4, 0.2, 0.6, 0.9
    F = np.array([[0.0, f], [g, 0.0]])
    result = hitscan.solve_radiosity(F, [2.0, 0.0], [r1, r2], method=method)
    b1 = 2.0 / (1 - r1 * r2 * f * g)
    assert result.radiosity == pytest.approx([b1, r2 * g * b1], rel=1e-9)
    assert result.irradiance == pytest.approx(F @ result.radiosity)
    assert result.residual <= radiosity.DEFAULT_TOLERANCE and result.iterations > 1


def test_gauss_seidel_converges_faster_than_jacobi():
    F = cases.closed_box().exact
    e = np.eye(6)[0]
    gs = hitscan.solve_radiosity(F, e, 0.9)
    jacobi = hitscan.solve_radiosity(F, e, 0.9, method="jacobi")
    assert gs.radiosity == pytest.approx(jacobi.radiosity, rel=1e-8)
    assert gs.iterations < jacobi.iterations


def test_channels_solve_independently():
    F = cases.closed_box().exact
    rng = np.random.default_rng(0)
    e = rng.random((6, 3))
    rho = rng.uniform(0, 0.95, (6, 3))
    rgb = hitscan.solve_radiosity(F, e, rho).radiosity
    for c in range(3):
        one = hitscan.solve_radiosity(F, e[:, c], rho[:, c]).radiosity
        assert rgb[:, c] == pytest.approx(one, rel=1e-8)
    grey = hitscan.solve_radiosity(F, e, rho[:, 0]).radiosity  # (P,) reflectance, (P, C) E
    assert grey[:, 1] == pytest.approx(hitscan.solve_radiosity(F, e[:, 1], rho[:, 0])
                                       .radiosity, rel=1e-8)


def test_energy_conservation_closed_box():
    """Everything emitted inside a closed box is absorbed: exactly with the exact view
    factors, up to their Monte Carlo error with estimated ones."""
    case = cases.closed_box()
    areas = np.ones(6)
    e = np.array([3.0, 0, 0, 1.0, 0, 0])
    rho = np.array([0.2, 0.5, 0.7, 0.9, 0.3, 0.6])
    exact = hitscan.solve_radiosity(case.exact, e, rho).energy_balance(areas)
    assert exact["emitted"] == pytest.approx(4.0)
    assert exact["absorbed"] == pytest.approx(4.0, rel=1e-6)  # the formulas' rows sum to 1
    vf = hitscan.view_factors(case.mesh, case.groups, samples=1 << 16, seed=1)
    balance = hitscan.solve_radiosity(vf, e, rho).energy_balance()  # areas from vf
    assert balance["escaped"] == pytest.approx(0.0, abs=1e-12)
    assert abs(balance["imbalance"]) < 0.01 * balance["emitted"]


def test_energy_balance_counts_escaping_light():
    case = cases.parallel_rectangles()
    vf = hitscan.view_factors(case.mesh, case.groups, samples=1 << 16, seed=2)
    balance = hitscan.solve_radiosity(vf, [1.0, 0.0], 0.5).energy_balance()
    assert balance["escaped"] > 0.7
    assert abs(balance["imbalance"]) < 0.01
    with pytest.raises(hitscan.HitscanError, match="no patch areas"):
        hitscan.solve_radiosity(vf.F, [1.0, 0.0], 0.5).energy_balance()


F2 = np.array([[0.0, 0.5], [0.5, 0.0]])


@pytest.mark.parametrize("F,e,rho,message", [
    (F2, [1, 0], [0.5, 1.0], r"reflectance\[1\] = 1; expected 0 <= reflectance < 1"),
    (F2, [1, 0], -0.1, "reflectance = -0.1"),
    (F2, [1, 0, 0], 0.5, r"emission has shape \(3,\) but F is 2 x 2"),
    (F2, [1, -1], 0.5, r"emission\[1\] = -1; expected >= 0"),
    (F2, [1, np.nan], 0.5, "expected finite numbers"),
    (F2, [1, 0], [0.5, 0.5, 0.5], r"reflectance has shape \(3,\)"),
    (np.zeros((2, 3)), [1, 0], 0.5, r"F has shape \(2, 3\); expected a square"),
    (-F2, [1, 0], 0.5, "expected view factors >= 0"),
    (F2, "x", 0.5, "emission cannot be read as numbers"),
])
def test_bad_input(F, e, rho, message):
    with pytest.raises(hitscan.HitscanError, match=message):
        hitscan.solve_radiosity(F, e, rho)


def test_no_convergence_is_an_error():
    F = np.array([[0.0, 1.0], [1.0, 0.0]])
    with pytest.raises(hitscan.HitscanError, match="no convergence after 3 iterations.*sum to "
                       "up to 0.9990"):
        hitscan.solve_radiosity(F, [1.0, 0.0], 0.999, max_iterations=3)
    with pytest.raises(hitscan.HitscanError, match="method = 'sor'"):
        hitscan.solve_radiosity(F, [1.0, 0.0], 0.5, method="sor")


def test_point_light_irradiance():
    """cos / d^2 averaged over each patch, 0 where the light is hidden or behind the patch."""
    case = cases.hidden_rectangles()  # a square facing up, one facing down, a plate between
    scene = hitscan.build(case.mesh)
    below = radiosity.point_light_irradiance(scene, case.groups, [0.5, 0.5, -4.0])
    assert below[0] == 0  # behind the lower square
    assert below[1] == 0  # the lower square and the plate hide it from the upper one
    between = radiosity.point_light_irradiance(scene, case.groups, [0.5, 0.5, 0.9])
    assert between[0] == 0 and between[1] > 1  # the plate hides it from the lower square
    lone = hitscan.build(cases.parallel_rectangles().mesh)
    two = radiosity.point_light_irradiance(lone, [[0, 1]], [0.5, 0.5, -4.0], two_sided=True)
    assert two[0] == pytest.approx(1 / 16, rel=0.03)  # 4 units below: about 1/16


def test_light_patches_and_render(tmp_path, capsys):
    mesh = hitscan.load("bunny")
    scene = hitscan.build(mesh)
    groups = grid_patches(mesh, 3)
    lit = radiosity.light_patches(scene, groups, light=[0.0, 0.5, 0.0], samples=256)
    values = lit.triangle_values
    assert values.shape == (mesh.triangle_count,) and np.all(np.isfinite(values))
    assert values.max() > 0
    image = render(scene, 48, 36, mode="radiosity", triangle_values=values)
    assert image.shape == (36, 48, 3) and len(np.unique(image.reshape(-1, 3), axis=0)) > 5
    with pytest.raises(hitscan.HitscanError, match="needs triangle_values"):
        render(scene, 8, 8, mode="radiosity")
    with pytest.raises(hitscan.HitscanError, match="mode = 'x'"):
        render(scene, 8, 8, mode="x")


def test_cli_render_radiosity(tmp_path, capsys):
    out = tmp_path / "r.png"
    assert main(["render", "-o", str(out), "--size", "40x30", "--mode", "radiosity",
                 "--patch-grid", "3", "--samples", "128", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "patches" in printed and "Gauss-Seidel" in printed
    with Image.open(out) as im:
        assert im.size == (40, 30)


def test_cli_render_radiosity_emission(tmp_path, capsys):
    trimesh = pytest.importorskip("trimesh")
    case = cases.closed_box()
    scene = tmp_path / "box.ply"
    trimesh.Trimesh(case.mesh.vertices, case.mesh.faces, process=False).export(scene)
    groups = tmp_path / "g.txt"
    groups.write_text(" ".join(map(str, case.groups)))
    emission = tmp_path / "e.txt"
    emission.write_text("0\n0\n0\n0\n0\n1\n")
    out = tmp_path / "box.png"
    args = ["render", str(scene), "-o", str(out), "--size", "32x24", "--mode", "radiosity",
            "--groups", str(groups), "--samples", "512", "--camera=0.5,0.5,0.5/0,0.5,0.5"]
    assert main(args + ["--emission", str(emission)]) == 0
    emission.write_text("0\n1\n")
    assert main(args + ["--emission", str(emission)]) == 2
    assert "emission has shape (2,)" in capsys.readouterr().err
    assert main(args + ["--reflectance", "1"]) == 2
