"""`products.RowProduct` (scipy's compiled CSR kernels called directly) against `A @ x`: the same
routine with the same arguments, so equal bit for bit; and a 20-coach train stepped through it
equals the train stepped with the plain products."""

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from vbi_fmus.multibody_vehicle.vbi_multibody import build_model
from vbi_fmus.multibody_vehicle.vbi_multibody import products as products_module
from vbi_fmus.multibody_vehicle.vbi_multibody.library import train
from vbi_fmus.multibody_vehicle.vbi_multibody.products import RowProduct


@pytest.mark.parametrize("sparse", [True, False])
def test_row_product_equals_the_matrix_product(sparse):
    rng = np.random.default_rng(4)
    dense = rng.standard_normal((70, 90)) * (rng.random((70, 90)) < 0.1)
    A = csr_matrix(dense) if sparse else dense
    product = RowProduct(A)
    assert product.direct == sparse
    x = rng.standard_normal(90)
    assert np.array_equal(product(x), A @ x)
    X = rng.standard_normal((3, 90)).T  # F-ordered, as the model's (ny, 3) view of its rows
    assert np.array_equal(product.columns(X), np.asarray(A @ X))
    assert np.array_equal(product(X[:, 1]), A @ X[:, 1])  # a strided vector: the fallback


def test_train_steps_bit_for_bit_as_with_plain_products(monkeypatch):
    def run():
        model = build_model(train(20), contact="unilateral")
        n = model.description.n_axles
        model.place(np.zeros(n), np.zeros(n))
        out = []
        for k in range(1, 60):
            w = 1e-3 * np.sin(0.2 * k + 0.1 * np.arange(n))
            model.step(1e-3, w, None)
            out.append(np.concatenate((model.contact_force, model.wheel_z, model.body_motion().ravel())))
        return np.array(out), model

    fast, model = run()
    assert model._reaction.direct and model._inverse[1e-3][2].direct  # the direct path was used
    monkeypatch.setattr(products_module, "csr_matvec", None)  # RowProduct now falls back to A @ x
    plain, model = run()
    assert not model._reaction.direct
    assert np.array_equal(fast, plain)
