import torch

from tscl.rl.networks import GridCNNActorCritic, count_parameters, make_network


def generator(seed=0):
    return torch.Generator().manual_seed(seed)


def test_mlp_has_about_400k_weights_and_both_heads():
    model = make_network("mlp", (25, 25, 3), 6, (192, 192), generator())
    assert 380_000 <= count_parameters(model) <= 420_000  # thesis: "roughly 400'000 weights"
    logits, value = model(torch.zeros(5, 25, 25, 3, dtype=torch.uint8))
    assert logits.shape == (5, 6) and value.shape == (5,)


def test_cnn_follows_the_appendix():
    model = make_network("cnn", (25, 25, 3), 6, (), generator())
    convs = [m for m in model.convolutions if isinstance(m, torch.nn.Conv2d)]
    assert [c.out_channels for c in convs] == [16, 16, 32, 64]
    assert [c.kernel_size[0] for c in convs] == [2, 3, 3, 3]
    assert [c.stride[0] for c in convs] == [1, 1, 1, 3]
    dense = [m for m in model.convolutions if isinstance(m, torch.nn.Linear)]
    assert dense[0].in_features == 64 * 6 * 6 and dense[0].out_features == 128
    assert isinstance(model, GridCNNActorCritic)
    logits, value = model(torch.zeros(2, 25, 25, 3, dtype=torch.uint8))
    assert logits.shape == (2, 6) and value.shape == (2,)


def test_initialisation_depends_only_on_the_generator():
    a = make_network("mlp", (25, 25, 3), 6, (64,), generator(1))
    torch.manual_seed(123)  # global state must not matter
    b = make_network("mlp", (25, 25, 3), 6, (64,), generator(1))
    c = make_network("mlp", (25, 25, 3), 6, (64,), generator(2))
    for pa, pb, _pc in zip(a.parameters(), b.parameters(), c.parameters(), strict=True):
        assert torch.equal(pa, pb)
    assert not all(
        torch.equal(pa, pc) for pa, pc in zip(a.parameters(), c.parameters(), strict=True)
    )
