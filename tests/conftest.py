import pytest
import torch


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread():
    # Jobs run with one torch thread per worker; tests do the same so results match.
    torch.set_num_threads(1)
