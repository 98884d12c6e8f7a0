"""The interleaved records the pair loops read of a neighbour: `Model.constants` (mass, material) and
`Scratch.record` (the renormalisation outputs a scheme's flux reads). Their typed arrays are strided
views of the same storage, so what a kernel writes through a view must be what the scheme's reader
(`fields.particle_reader`) returns, field by field, for every record layout a scheme has."""

import functools
import itertools
import math

import numpy as np
import pytest
import warp as wp

from helpers import lattice
from warpsph.sim.fields import NEIGHBOUR_GRADIENTS, GradientRecord, mat23, mat42
from warpsph.sim.model import FREE, Constants, Material, MaterialProps, Model, Record
from warpsph.schemes import get_scheme
from warpsph.schemes.base import GRADIENT_OPTIONS, MOMENTUM_OPTIONS, MUSCL_OPTIONS, parse_variant, variant_label
from warpsph.solver import Scratch

MATERIALS = [Material("a", 7800.0, 200e9, 0.3), Material("b", 2700.0, 67.5e9, 0.34)]


def _one_variant_per_layout():
    """A variant label for each distinct record layout over every scheme and option."""
    out = {}
    for (name, muscls), gradient, momentum in itertools.product(MUSCL_OPTIONS.items(), GRADIENT_OPTIONS, MOMENTUM_OPTIONS):
        for muscl in muscls:
            scheme = get_scheme(name, muscl, gradient, momentum)
            out.setdefault((scheme.record.names, scheme.gradient), variant_label(name, muscl, gradient, momentum))
    return sorted(out.values())


LAYOUTS = _one_variant_per_layout()


@functools.cache
def _reader_kernel(label, one_material=False):
    scheme = get_scheme(*parse_variant(label))
    read = scheme.reader(one_material)
    G = scheme.record.dtype

    @wp.kernel(module="unique")
    def read_all(rec: wp.array(dtype=Record), constants: wp.array(dtype=Constants),
                 materials: wp.array(dtype=MaterialProps), grads: wp.array(dtype=G), L: wp.array(dtype=wp.mat22),
                 K: wp.array(dtype=mat23), grad_rho: wp.array(dtype=wp.vec2), grad_p: wp.array(dtype=wp.vec2),
                 slope: wp.array(dtype=wp.mat22), grad_sigma: wp.array(dtype=mat42), material: wp.array(dtype=wp.int32),
                 rho0: wp.array(dtype=float)):
        k = wp.tid()
        q = wp.static(read)(k, rec, constants, materials, grads)
        L[k] = q.L
        K[k] = q.K
        grad_rho[k] = q.grad_rho
        grad_p[k] = q.grad_p
        slope[k] = q.grad_v_slope
        grad_sigma[k] = q.grad_sigma
        material[k] = q.material
        rho0[k] = q.props.rho0

    return read_all


def _model(n, device, **kw):
    return Model(x0=lattice(n, 1, 0.01), mass=kw.pop("mass", np.full(n, 0.78)), material=kw.pop("material", np.arange(n) % 2),
                 kind=np.full(n, FREE, np.int32), v_prescribed=np.zeros((n, 2)), materials=MATERIALS, dx=0.01, h=0.015,
                 device=device, **kw)


def test_every_layout_is_tested():
    """The layouts below cover those of every scheme x MUSCL x gradient x momentum option (at least the
    seven, delta, riemann_p+pu and riemann_sigma+test1 among them)."""
    assert len(LAYOUTS) >= 7
    assert {"delta", "riemann_sigma+test1", "riemann_p+pu"} <= set(LAYOUTS)


@pytest.mark.parametrize("label", LAYOUTS)
def test_the_reader_returns_what_was_written(device, label):
    """Random values written through the scratch's typed arrays come back from the scheme's reader exactly
    for the fields its record holds (zero for the others, which the reader leaves out); grad_v is the
    slopes' array itself under the linear fit (the MUSCL slopes are eq. 30's gradient)."""
    _check_reader(device, label, one_material=False)


@pytest.mark.parametrize("label", ["delta", "riemann_sigma+test1"])
def test_the_one_material_reader_returns_material_0(device, label):
    """The reader of the one-material loops (`LoopBuild.one_material`) returns material 0 and its constants
    for every particle, whatever the constants record holds, and the written fields as the general reader."""
    _check_reader(device, label, one_material=True)


def _check_reader(device, label, one_material):
    scheme = get_scheme(*parse_variant(label))
    n = 37
    scratch = Scratch(n, device, scheme.record, scheme.gradient == "quadratic")
    assert (scratch.grad_v is scratch.grad_v_slope) == (scheme.gradient == "linear")
    rng = np.random.default_rng(7)
    shapes = {name: (n,) + shape for name, shape, _ in NEIGHBOUR_GRADIENTS}
    written = {name: rng.standard_normal(shapes[name]).astype(np.float32) for name in shapes}
    for name in shapes:  # all of them: views that overlapped would overwrite one another
        getattr(scratch, name).assign(written[name])
    model = _model(n, device)  # materials 0 and 1 alternate
    state = model.state()
    out = {name: wp.zeros(n, dtype=dtype, device=device) for name, _, dtype in NEIGHBOUR_GRADIENTS}
    material, rho0 = wp.zeros(n, dtype=wp.int32, device=device), wp.zeros(n, dtype=float, device=device)
    wp.launch(_reader_kernel(label, one_material), n, inputs=[state.rec, model.constants, model.materials,
                                                              scratch.record, *out.values(), material, rho0],
              device=device)
    expect = np.zeros(n, np.int32) if one_material else np.arange(n) % 2
    np.testing.assert_array_equal(material.numpy(), expect)
    np.testing.assert_array_equal(rho0.numpy(), np.array([MATERIALS[k].density for k in expect], np.float32))
    for name in shapes:
        got = out[name].numpy()
        if name in scheme.record.names:
            np.testing.assert_array_equal(got, written[name], err_msg=f"{label}: {name}")
            np.testing.assert_array_equal(getattr(scratch, name).numpy(), written[name], err_msg=f"{label}: {name} view")
        else:
            assert not got.any(), f"{label}: {name} is not in the record but was read"


def test_the_records_hold_what_the_flux_reads():
    """Each scheme's record holds the gradients its flux reads of a neighbour (one struct per particle, read
    through one address per neighbour)."""
    expect = {"delta": {"grad_rho"}, "riemann_p": set(), "riemann_p+pu": {"grad_p", "grad_v_slope"},
              "riemann_sigma+test1": {"grad_rho", "grad_v_slope", "grad_sigma"},
              "riemann_sigma+test2": {"grad_v_slope", "grad_sigma"},
              "riemann_sigma+test1:quadratic,consistent": {"L", "K", "grad_rho", "grad_v_slope", "grad_sigma"},
              "delta:linear,consistent": {"L", "grad_rho"}}
    floats = {name: math.prod(shape) for name, shape, _ in NEIGHBOUR_GRADIENTS}
    for label, names in expect.items():
        record = get_scheme(*parse_variant(label)).record
        assert set(record.names) == names, label
        assert record.size == 4 * max(1, sum(floats[k] for k in names)), label


def test_a_record_of_unknown_or_unordered_names_is_refused():
    with pytest.raises(ValueError, match="must be distinct names"):
        GradientRecord(("grad_v",))
    with pytest.raises(ValueError, match="must be distinct names"):
        GradientRecord(("grad_sigma", "grad_rho"))


def test_mass_and_material_are_views_of_the_constants(device):
    """`Model.mass` and `Model.material` read and write the same storage as `Model.constants`, each its own
    half of every record."""
    n = 5
    model = _model(n, device, mass=np.arange(1, n + 1) * 0.5, material=[0, 1, 1, 0, 1], ghost_capacity=2)
    c = model.constants.numpy()
    np.testing.assert_array_equal(c["mass"], [0.5, 1.0, 1.5, 2.0, 2.5, 0.0, 0.0])
    np.testing.assert_array_equal(c["material"], [0, 1, 1, 0, 1, 0, 0])
    model.mass.assign(np.full(n + 2, 3.0, np.float32))
    np.testing.assert_array_equal(model.constants.numpy()["material"], [0, 1, 1, 0, 1, 0, 0])
    np.testing.assert_array_equal(model.constants.numpy()["mass"], np.full(n + 2, 3.0))
    model.material.assign(np.ones(n + 2, np.int32))
    np.testing.assert_array_equal(model.constants.numpy()["mass"], np.full(n + 2, 3.0))
    np.testing.assert_array_equal(model.constants.numpy()["material"], np.ones(n + 2))


@pytest.mark.parametrize("material", [[0, 1], [0, 1, 2, 0, 1], [0, -1, 0, 0, 1]])
def test_a_material_index_out_of_range_is_refused(material):
    """One material index per particle, each naming one of the model's materials (the pair loops index the
    materials with it unchecked)."""
    with pytest.raises(ValueError, match="material must hold one index"):
        _model(5, "cpu", material=material)
