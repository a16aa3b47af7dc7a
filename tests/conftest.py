import pytest

import nnadapt


@pytest.fixture(scope="session")
def paper_results():
    """The six experiments of docs/method.md §5 with the shipped settings (about 0.1 s each)."""
    return {sc.name: nnadapt.simulate(sc) for sc in nnadapt.paper_scenarios()}
