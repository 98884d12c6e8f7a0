"""The interleaved records the pair loops read of a neighbour: `Model.constants` (mass, material) and
`Scratch.record` (the renormalisation outputs a scheme's flux reads). Their typed arrays are strided
views of the same storage, so what a kernel writes through a view must be what the scheme's reader
(`fields.particle_reader`) returns, field by field, for every scheme's record layout."""

import numpy as np
import pytest
import warp as wp

from helpers import lattice
from warpsph.fields import NEIGHBOUR_GRADIENTS
from warpsph.model import FREE, Constants, Material, Model, MaterialProps, Record
from warpsph.schemes import get_scheme, parse_variant
from warpsph.solver import Scratch

VARIANTS = ["delta", "riemann_p+pu", "riemann_sigma+test1", "riemann_sigma+test2", "riemann_sigma+test1:quadratic,consistent",
            "riemann_p+pu:quadratic,consistent", "riemann_sigma"]


def _reader_kernel(scheme):
    read = scheme.read
    G = scheme.record.dtype

    @wp.kernel
    def read_all(rec: wp.array(dtype=Record), constants: wp.array(dtype=Constants),
                 materials: wp.array(dtype=MaterialProps), grads: wp.array(dtype=G), L: wp.array(dtype=wp.mat22),
                 K: wp.array(dtype=wp.types.matrix(shape=(2, 3), dtype=float)), grad_rho: wp.array(dtype=wp.vec2),
                 grad_p: wp.array(dtype=wp.vec2), slope: wp.array(dtype=wp.mat22),
                 grad_sigma: wp.array(dtype=wp.types.matrix(shape=(4, 2), dtype=float)), material: wp.array(dtype=wp.int32)):
        k = wp.tid()
        q = wp.static(read)(k, rec, constants, materials, grads)
        L[k] = q.L
        K[k] = q.K
        grad_rho[k] = q.grad_rho
        grad_p[k] = q.grad_p
        slope[k] = q.grad_v_slope
        grad_sigma[k] = q.grad_sigma
        material[k] = q.material

    return read_all


@pytest.mark.parametrize("label", VARIANTS)
def test_the_reader_returns_what_the_views_hold(device, label):
    """Random values written through the scratch's typed arrays come back from the scheme's reader exactly
    for the fields its record holds (zero for the others, which the reader leaves out)."""
    scheme = get_scheme(*parse_variant(label))
    n = 37
    scratch = Scratch(n, device, scheme.record, scheme.gradient == "quadratic")
    rng = np.random.default_rng(7)
    shapes = {name: (n,) + shape for name, shape, _ in NEIGHBOUR_GRADIENTS}
    written = {name: rng.standard_normal(shapes[name]).astype(np.float32) for name in shapes}
    for name in shapes:  # all of them: views that overlapped would overwrite one another
        getattr(scratch, name).assign(written[name])
    x = lattice(37, 1, 0.01)
    model = Model(x0=x, mass=np.full(n, 0.78), material=np.arange(n) % 2, kind=np.full(n, FREE, np.int32),
                  v_prescribed=np.zeros((n, 2)), materials=[Material("a", 7800.0, 200e9, 0.3), Material("b", 2700.0, 67.5e9, 0.34)],
                  dx=0.01, h=0.015, device=device)
    state = model.state()
    out = {name: wp.zeros(n, dtype=dtype, device=device) for name, _, dtype in NEIGHBOUR_GRADIENTS}
    material = wp.zeros(n, dtype=wp.int32, device=device)
    wp.launch(_reader_kernel(scheme), n, inputs=[state.rec, model.constants, model.materials, scratch.record,
                                                 *out.values(), material], device=device)
    np.testing.assert_array_equal(material.numpy(), np.arange(n) % 2)
    for name in shapes:
        got = out[name].numpy()
        if name in scheme.record.names:
            np.testing.assert_array_equal(got, written[name], err_msg=f"{label}: {name}")
            np.testing.assert_array_equal(getattr(scratch, name).numpy(), written[name], err_msg=f"{label}: {name} view")
        else:
            assert not got.any(), f"{label}: {name} is not in the record but was read"


def test_the_records_hold_what_the_flux_reads():
    """Each scheme's record holds the gradients its flux reads of a neighbour (docs/PERFORMANCE.md item 22)."""
    expect = {"delta": {"grad_rho"}, "riemann_p": set(), "riemann_p+pu": {"grad_p", "grad_v_slope"},
              "riemann_sigma+test1": {"grad_rho", "grad_v_slope", "grad_sigma"},
              "riemann_sigma+test2": {"grad_v_slope", "grad_sigma"},
              "riemann_sigma+test1:quadratic,consistent": {"L", "K", "grad_rho", "grad_v_slope", "grad_sigma"},
              "delta:linear,consistent": {"L", "grad_rho"}}
    for label, names in expect.items():
        record = get_scheme(*parse_variant(label)).record
        assert set(record.names) == names, label
        assert record.size == 4 * max(1, sum({"L": 4, "K": 6, "grad_rho": 2, "grad_p": 2, "grad_v_slope": 4,
                                              "grad_sigma": 8}[k] for k in names))


def test_mass_and_material_are_views_of_the_constants(device):
    """`Model.mass` and `Model.material` read and write the same storage as `Model.constants`."""
    n = 5
    model = Model(x0=lattice(5, 1, 0.01), mass=np.arange(1, n + 1) * 0.5, material=[0, 1, 1, 0, 1],
                  kind=np.full(n, FREE, np.int32), v_prescribed=np.zeros((n, 2)),
                  materials=[Material("a", 7800.0, 200e9, 0.3), Material("b", 2700.0, 67.5e9, 0.34)], dx=0.01, h=0.015,
                  ghost_capacity=2, device=device)
    c = model.constants.numpy()
    np.testing.assert_array_equal(c["mass"], [0.5, 1.0, 1.5, 2.0, 2.5, 0.0, 0.0])
    np.testing.assert_array_equal(c["material"], [0, 1, 1, 0, 1, 0, 0])
    model.mass.assign(np.full(n + 2, 3.0, np.float32))
    np.testing.assert_array_equal(model.constants.numpy()["material"], [0, 1, 1, 0, 1, 0, 0])
    np.testing.assert_array_equal(model.constants.numpy()["mass"], np.full(n + 2, 3.0))
