"""View factors: the analytic cases (within three standard errors, and within 1e-3 at the
default budget), reciprocity and closure, occlusion, one- and two-sided patches, bad groups,
the target error, and the `hitscan viewfactor` command."""

import math
import warnings

import numpy as np
import pytest

import hitscan
from hitscan.radiometry import viewfactor as vf
from hitscan.radiometry import viewfactor_cases as cases
from hitscan.cli import main

ANALYTIC = sorted(cases.ANALYTIC)


@pytest.fixture(scope="module")
def built():
    """Each analytic case with its scene, built once."""
    out = {}
    for name in ANALYTIC:
        case = cases.ANALYTIC[name]()
        out[name] = (case, hitscan.build(case.mesh))
    return out


def assert_within(result, case, sigmas, absolute=None):
    err = np.abs(result.F - case.exact)
    allowed = sigmas * result.stderr
    assert np.all((err <= allowed) | (err == 0)), (case.name, result.F, case.exact, result.stderr)
    if absolute is not None:
        assert err.max() < absolute, (case.name, err.max())


@pytest.mark.parametrize("name", ANALYTIC)
def test_analytic_default_budget(name, built):
    """The issue's criterion: every exactly known entry within 3 standard errors and 1e-3."""
    case, scene = built[name]
    result = hitscan.view_factors(scene, case.groups, seed=1)
    assert result.samples == vf.DEFAULT_SAMPLES and result.method == "rays"
    assert_within(result, case, 3, absolute=1e-3)


@pytest.mark.parametrize("name", ["coaxial_discs", "parallel_rectangles",
                                  "half_hidden_rectangles"])
def test_analytic_area_method(name, built):
    """Point pairs, on the cases without a shared edge (where its error estimate holds)."""
    case, scene = built[name]
    result = hitscan.view_factors(scene, case.groups, samples=1 << 17, method="area", seed=2)
    assert_within(result, case, 3, absolute=3e-3)


@pytest.mark.parametrize("name", ANALYTIC)
@pytest.mark.parametrize("seed", [3, 4])
def test_analytic_small_budget(name, seed, built):
    case, scene = built[name]
    result = hitscan.view_factors(scene, case.groups, samples=1 << 14, seed=seed)
    assert_within(result, case, 3)
    assert result.stderr[case.main] < 5e-3


def test_area_method_warns_on_touching_patches(built):
    case, scene = built["perpendicular_rectangles"]
    with pytest.warns(UserWarning, match="groups 0 and 1 share a vertex"):
        hitscan.view_factors(scene, case.groups, samples=64, method="area")
    case, scene = built["parallel_rectangles"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        hitscan.view_factors(scene, case.groups, samples=64, method="area")


def test_exact_formulas():
    # The contour integral of two polygons converges to the disc formula as O(1/n^2) ...
    disc = vf.exact_parallel_discs(1.0, 1.0, 1.0)
    assert disc == pytest.approx((3 - math.sqrt(5)) / 2, rel=1e-14)
    gaps = [abs(cases.coaxial_discs(segments=n).exact[0, 1] - disc) for n in (16, 32, 64)]
    assert gaps[0] > gaps[1] > gaps[2] and 3.5 < gaps[0] / gaps[1] < 4.5
    # ... and reproduces the rectangle formula (separated rectangles, any size).
    c = cases.parallel_rectangles(2.0, 0.5, 0.7)
    assert vf.exact_polygons(*c.polygons) == pytest.approx(c.exact[0, 1], rel=1e-10)
    # Catalogue values, and reciprocity of the perpendicular formula.
    assert vf.exact_parallel_rectangles(1, 1, 1) == pytest.approx(0.1998, abs=1e-4)
    assert vf.exact_perpendicular_rectangles(1, 1, 1) == pytest.approx(0.2000, abs=1e-4)
    assert 2 * vf.exact_perpendicular_rectangles(1, 2, 3) == pytest.approx(
        3 * vf.exact_perpendicular_rectangles(1, 3, 2), rel=1e-12)
    # Unequal discs: A1 F12 = A2 F21.
    assert 0.25 * vf.exact_parallel_discs(0.5, 1.5, 0.8) == pytest.approx(
        2.25 * vf.exact_parallel_discs(1.5, 0.5, 0.8), rel=1e-12)


def test_closed_box_reciprocity_and_closure():
    case = cases.closed_box()
    result = hitscan.view_factors(case.mesh, case.groups, samples=1 << 17, seed=5)
    assert np.all(np.abs(result.F - case.exact) <= 4 * result.stderr + 1e-15)
    checks = result.checks()
    # Rays from inside a closed box all land on a patch: every row sums to 1 exactly.
    assert checks["closure"]["max_abs"] < 1e-12
    assert np.allclose(result.row_sums, 1.0)
    assert checks["reciprocity"]["max_z"] < 4
    assert checks["reciprocity"]["max_abs"] < 0.02
    text = result.format_checks()
    assert "reciprocity" in text and "closure" in text


def test_closure_reports_an_open_scene():
    """Two squares facing each other: most rays escape, and the check says so."""
    case = cases.parallel_rectangles()
    result = hitscan.view_factors(case.mesh, case.groups, samples=1 << 14, seed=6)
    closure = result.checks()["closure"]
    assert closure["max_abs"] == pytest.approx(1 - case.exact[0, 1], abs=0.02)
    assert closure["z"] > 100


@pytest.mark.parametrize("method", vf.METHODS)
def test_fully_hidden_patch_gives_zero(method):
    case = cases.hidden_rectangles()
    result = hitscan.view_factors(case.mesh, case.groups, samples=1 << 14, method=method)
    assert np.all(result.F == 0) and np.all(result.stderr == 0)


@pytest.mark.parametrize("method", vf.METHODS)
def test_one_and_two_sided(method):
    """A receiver turned away is invisible to one-sided patches and seen by two-sided ones."""
    case = cases.parallel_rectangles()
    faces = np.asarray(case.mesh.faces).copy()
    faces[2:] = faces[2:, ::-1]
    mesh = hitscan.Mesh(case.mesh.vertices, faces)
    one = hitscan.view_factors(mesh, case.groups, samples=1 << 14, method=method)
    assert np.all(one.F == 0)
    two = hitscan.view_factors(mesh, case.groups, samples=1 << 15, method=method,
                               two_sided=True, seed=7)
    assert two.two_sided
    assert_within(two, case, 3)


def test_two_sided_counts_both_faces():
    """A two-sided square between two others sees each with one face: its row sums both."""
    s = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    quads = [s[::-1] - [0, 0, 1], s, s[::-1] + [0, 0, 1]]
    tris = [[q[0], q[1], q[2]] for q in quads] + [[q[0], q[2], q[3]] for q in quads]
    tri = np.asarray(tris).reshape(-1, 3)
    mesh = hitscan.Mesh(tri, np.arange(len(tri)).reshape(-1, 3))
    groups = np.array([0, 1, 2, 0, 1, 2])
    result = hitscan.view_factors(mesh, groups, samples=1 << 15, two_sided=True, seed=8)
    exact = vf.exact_parallel_rectangles(1, 1, 1)
    assert result.F[1, 0] == pytest.approx(exact, abs=4 * result.stderr[1, 0])
    assert result.F[1, 2] == pytest.approx(exact, abs=4 * result.stderr[1, 2])
    assert result.row_sums[1] == pytest.approx(2 * exact, abs=0.02)


def test_groups_as_ids_or_lists_agree():
    case = cases.parallel_rectangles()
    ids = np.where(case.groups == 0, 7, 3)  # not contiguous, not in triangle order
    a = hitscan.view_factors(case.mesh, ids, samples=4096, seed=9)
    b = hitscan.view_factors(case.mesh, [[2, 3], [0, 1]], samples=4096, seed=9)
    assert list(a.labels) == [3, 7] and list(b.labels) == [0, 1]
    assert np.array_equal(a.F, b.F) and np.array_equal(a.stderr, b.stderr)
    F, stderr = a  # unpacks as the (F, stderr)
    assert F is a.F and stderr is a.stderr


def test_unassigned_triangles_still_block():
    case = cases.hidden_rectangles()
    groups = case.groups.copy()
    assert (groups == -1).sum() == 2
    result = hitscan.view_factors(case.mesh, groups, samples=1024)
    assert len(result.labels) == 2 and np.all(result.F == 0)


def test_seed_reproducible():
    case = cases.perpendicular_rectangles()
    scene = hitscan.build(case.mesh)
    a = hitscan.view_factors(scene, case.groups, samples=5000, seed=11)
    b = hitscan.view_factors(scene, case.groups, samples=5000, seed=11)
    c = hitscan.view_factors(scene, case.groups, samples=5000, seed=12)
    assert np.array_equal(a.F, b.F) and not np.array_equal(a.F, c.F)


def test_target_stderr():
    case = cases.parallel_rectangles()
    scene = hitscan.build(case.mesh)
    result = hitscan.view_factors(scene, case.groups, samples=1 << 22, target_stderr=2e-3,
                                  seed=13)
    assert result.stderr.max() <= 2e-3
    assert result.samples < 1 << 18  # stopped once met, long before the budget
    capped = hitscan.view_factors(scene, case.groups, samples=20000, target_stderr=1e-6)
    assert capped.samples == 20000 and capped.stderr.max() > 1e-6


def test_sampler_is_area_uniform():
    """Every triangle of a patch gets its share of the points (within one) and the points
    cover it uniformly: the mean point of a fan is the fan's centroid."""
    case = cases.coaxial_discs(segments=12, radius=2.0)
    patches = vf.make_patches(case.mesh, case.groups)
    sampler = vf.PatchSampler(case.mesh, patches)
    rng = np.random.default_rng(0)
    points, k = sampler.stratified(np.array([0, 1]), 6000, rng)
    points, k = points.reshape(2, 6000, 3), k.reshape(2, 6000)
    counts = np.bincount(sampler.triangle[k[0]], minlength=12)
    assert counts.max() - counts.min() <= 1 and counts.sum() == 6000
    assert np.all(case.groups[sampler.triangle[k[1]]] == 1)
    assert np.allclose(points[0].mean(axis=0), [0, 0, 0], atol=0.02)
    assert np.allclose(sampler.normal[k[1]], [0, 0, -1])
    r = np.linalg.norm(points[0][:, :2], axis=1)
    # Area-uniform: the share within radius 1 is that circle's part of the 12-gon's area.
    assert np.mean(r < 1.0) == pytest.approx(math.pi / (6 * 4 * math.sin(math.pi / 6)),
                                             abs=0.005)


def test_grid_patches():
    mesh = hitscan.load("bunny")
    groups = vf.grid_patches(mesh, 4)
    patches = vf.make_patches(mesh, groups)
    assert len(groups) == mesh.triangle_count and 20 < len(patches) < 4 ** 3 * 6


BAD_GROUPS = [
    (np.zeros(3, int), "groups has 3 entries but the mesh has 4 triangles; expected one "
                       "group id per triangle"),
    ([[0, 1], []], "groups[1] is empty"),
    ([[0, 1], [1, 2]], "triangle 1 is in groups[0] and groups[1]"),
    ([[0, 0]], "triangle 0 is listed twice"),
    ([[0, 9]], "groups[0] contains triangle 9 but the mesh has 4 triangles"),
    ([[0.5, 1]], "expected a list of triangle indices"),
    (np.array([0, 0, 1.5, 1]), "groups has dtype float64; expected integer group ids"),
    (np.array([0, 0, -2, 1]), "groups[2] = -2"),
    (np.full(4, -1), "no triangle in a patch"),
    (np.zeros((2, 2), int), "groups has shape (2, 2)"),
    ([], "groups has 0 entries"),
]


@pytest.mark.parametrize("groups,message", BAD_GROUPS)
def test_bad_groups(groups, message):
    case = cases.parallel_rectangles()
    with pytest.raises(hitscan.HitscanError) as info:
        hitscan.view_factors(case.mesh, groups, samples=16)
    assert message in str(info.value)
    assert str(info.value).startswith("view_factors(): ")


def test_zero_area_group():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]], float)
    mesh = hitscan.Mesh(v, [[0, 1, 2], [0, 1, 3]])  # the second is degenerate
    with pytest.raises(hitscan.HitscanError, match="group 1 has zero area"):
        hitscan.view_factors(mesh, [0, 1], samples=16)


@pytest.mark.parametrize("kwargs,message", [
    ({"samples": 0}, "samples = 0"), ({"samples": 1.5}, "samples = 1.5"),
    ({"method": "guess"}, "method = 'guess'"), ({"target_stderr": 0}, "target_stderr = 0"),
    ({"target_stderr": float("nan")}, "target_stderr = nan"), ({"seed": "x"}, "seed = 'x'"),
])
def test_bad_options(kwargs, message):
    case = cases.parallel_rectangles()
    with pytest.raises(hitscan.HitscanError, match=message.replace("(", r"\(")):
        hitscan.view_factors(case.mesh, case.groups, **kwargs)


# --------------------------------------------------------------------------- command line

@pytest.fixture
def box_files(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    case = cases.closed_box()
    scene = tmp_path / "box.ply"
    trimesh.Trimesh(case.mesh.vertices, case.mesh.faces, process=False).export(scene)
    groups = tmp_path / "groups.csv"
    groups.write_text("group\n" + "\n".join(map(str, case.groups)) + "\n")
    return case, scene, groups


def test_cli_viewfactor(box_files, tmp_path, capsys):
    case, scene, groups = box_files
    out = tmp_path / "F.csv"
    assert main(["viewfactor", str(scene), "--groups", str(groups), "-o", str(out),
                 "--samples", "20000", "--seed", "3"]) == 0
    printed = capsys.readouterr().out
    assert "reciprocity" in printed and "closure" in printed and "6 x 6" in printed
    F = np.loadtxt(out, delimiter=",")
    stderr = np.loadtxt(tmp_path / "F.stderr.csv", delimiter=",")
    assert F.shape == stderr.shape == (6, 6)
    assert np.all(np.abs(F - case.exact) <= 5 * stderr + 1e-12)
    again = hitscan.view_factors(case.mesh, case.groups, samples=20000, seed=3)
    assert np.allclose(F, again.F, rtol=1e-7, atol=1e-12)


def test_cli_viewfactor_options(box_files, tmp_path, capsys):
    case, scene, _ = box_files
    npy = tmp_path / "groups.npy"
    np.save(npy, case.groups)
    err_out = tmp_path / "errors.csv"
    assert main(["viewfactor", str(scene), "--groups", str(npy), "-o", str(tmp_path / "a.csv"),
                 "--stderr-out", str(err_out), "--target-stderr", "0.004", "--two-sided",
                 "--no-progress"]) == 0
    assert "two-sided" in (tmp_path / "a.csv").read_text()
    assert np.loadtxt(err_out, delimiter=",").max() <= 0.004
    capsys.readouterr()
    assert main(["viewfactor", str(scene), "--groups", str(npy), "-o", str(tmp_path / "b.csv"),
                 "--method", "area", "--samples", "2048"]) == 0
    captured = capsys.readouterr()
    assert "area, 2,048 samples per entry" in captured.out
    assert captured.err.startswith("hitscan: warning: view_factors(): method='area' with "
                                   "patches that touch")


@pytest.mark.parametrize("content,message", [
    ("0\n0\n1\nx\n", "line 4: 'x' is not a number"),
    ("0 0 1 1.5", "'1.5' is not an integer group id"),
    ("# only a comment\n", "holds no values"),
    ("0\n0\n1\n", "groups has 3 entries but the mesh has 12 triangles"),
])
def test_cli_bad_groups_file(box_files, tmp_path, capsys, content, message):
    _, scene, _ = box_files
    bad = tmp_path / "bad.txt"
    bad.write_text(content)
    assert main(["viewfactor", str(scene), "--groups", str(bad), "-o",
                 str(tmp_path / "F.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hitscan: error: ") and len(err.strip().splitlines()) == 1
    assert message in err


@pytest.mark.parametrize("args,message", [
    (["--groups", "no/such/file.txt"], "cannot read it"),
    ([], "--groups"),
    (["--groups", "g.txt", "--target-stderr", "0"], "--target-stderr"),
    (["--groups", "g.txt", "--method", "guess"], "--method"),
])
def test_cli_viewfactor_usage(args, message, capsys):
    assert main(["viewfactor", *args]) == 2
    assert message in capsys.readouterr().err


def test_cli_unreadable_npy(box_files, tmp_path, capsys):
    _, scene, _ = box_files
    bad = tmp_path / "bad.npy"
    bad.write_bytes(b"not numpy")
    assert main(["viewfactor", str(scene), "--groups", str(bad)]) == 2
    assert "cannot read it as a .npy array" in capsys.readouterr().err
