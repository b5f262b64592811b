"""The sensing model (eq. 1) and the graph maths (range graph, Laplacian, lambda2).

References are independent of the code under test: hand-derived numbers, numpy and networkx.
"""

from __future__ import annotations

import itertools
import math

import networkx as nx
import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from effcov import geometry
from effcov.geometry import (
    adjacency,
    edge_code,
    is_connected,
    lambda2,
    lambda2_eig,
    lambda2_table,
    laplacian,
    pair_indices,
    pairwise_sq_distances,
    reachability,
    sensing_quality,
    sensing_quality_,
)


def _sense(fn, sq_dist, r, peak):
    """Call the out-of-place or the in-place sensing function on a copy of ``sq_dist``."""
    return fn(sq_dist.clone(), r, peak)


SENSING_FNS = pytest.mark.parametrize(
    "fn", [sensing_quality, sensing_quality_], ids=["out_of_place", "in_place"]
)


def _np_lambda2(graph: nx.Graph) -> float:
    """lambda2 of a networkx graph: numpy eigvalsh of L = D - A (0 for one node)."""
    if graph.number_of_nodes() < 2:
        return 0.0
    a = nx.to_numpy_array(graph, nodelist=sorted(graph.nodes), dtype=np.float64)
    lap = np.diag(a.sum(1)) - a
    return float(np.sort(np.linalg.eigvalsh(lap))[1])


def _graph(n: int, edges) -> nx.Graph:
    g = nx.Graph()
    g.add_nodes_from(range(n))
    g.add_edges_from(edges)
    return g


def _adj_tensor(graph: nx.Graph) -> torch.Tensor:
    n = graph.number_of_nodes()
    adj = torch.zeros(n, n, dtype=torch.bool)
    for i, k in graph.edges:
        adj[i, k] = adj[k, i] = True
    return adj


@st.composite
def graphs(draw, min_n: int = 1, max_n: int = 8) -> nx.Graph:
    """A random simple graph on ``min_n``..``max_n`` nodes."""
    n = draw(st.integers(min_n, max_n))
    pairs = list(itertools.combinations(range(n), 2))
    bits = draw(st.lists(st.booleans(), min_size=len(pairs), max_size=len(pairs)))
    return _graph(n, [p for p, b in zip(pairs, bits, strict=True) if b])


# ---------------------------------------------------------------- sensing model, eq. (1)
@SENSING_FNS
@pytest.mark.parametrize("r, peak", [(0.8, 1.0), (0.5, 2.0), (2.5, 0.3)])
def test_sensing_peaks_at_peak_sensing_on_the_poi(fn, r, peak):
    value = _sense(fn, torch.zeros(3, dtype=torch.float64), r, peak)
    torch.testing.assert_close(value, torch.full((3,), peak, dtype=torch.float64))


@SENSING_FNS
@pytest.mark.parametrize("r, peak", [(0.8, 1.0), (0.5, 2.0), (2.5, 0.3)])
def test_sensing_is_zero_at_exactly_the_radius_and_beyond(fn, r, peak):
    sq = torch.tensor([r * r, r * r * (1 + 1e-9), 4 * r * r, 1e6], dtype=torch.float64)
    value = _sense(fn, sq, r, peak)
    assert torch.equal(value, torch.zeros(4, dtype=torch.float64))


@SENSING_FNS
def test_sensing_is_zero_at_the_radius_in_float32(fn):
    # r = 0.5 is exact in binary: l = r^2 = 0.25 gives exactly 0
    sq = torch.tensor([0.25, 0.2500001, 3.0], dtype=torch.float32)
    assert torch.equal(_sense(fn, sq, 0.5, 1.0), torch.zeros(3))


@SENSING_FNS
@pytest.mark.parametrize("r, peak", [(0.8, 1.0), (1.0, 2.0), (2.5, 0.3)])
def test_sensing_at_half_radius_is_nine_sixteenths_of_peak(fn, r, peak):
    # l = r^2/4: M_p / r^4 (r^2/4 - r^2)^2 = M_p (3/4)^2 = 9/16 M_p
    value = _sense(fn, torch.tensor([r * r / 4], dtype=torch.float64), r, peak)
    assert value.item() == pytest.approx(9 / 16 * peak, rel=1e-12)


@SENSING_FNS
def test_sensing_hand_values_for_the_paper_radius(fn):
    # r = 0.8, M_p = 1: d = 0.2 -> (0.04 - 0.64)^2 / 0.4096 = 0.36 / 0.4096
    #                   d = 0.4 -> 0.2304 / 0.4096 = 0.5625; d = 0.6 -> 0.0784 / 0.4096
    sq = torch.tensor([0.04, 0.16, 0.36], dtype=torch.float64)
    expected = torch.tensor([0.87890625, 0.5625, 0.19140625], dtype=torch.float64)
    torch.testing.assert_close(_sense(fn, sq, 0.8, 1.0), expected, rtol=1e-12, atol=0)


@SENSING_FNS
def test_sensing_is_strictly_decreasing_in_distance_inside_the_radius(fn):
    r = 0.8
    d = torch.linspace(0.0, r, 201, dtype=torch.float64)[:-1]
    value = _sense(fn, d * d, r, 1.0)
    assert (value > 0).all()
    assert (value[1:] < value[:-1]).all()


def test_in_place_sensing_overwrites_and_returns_its_input():
    sq = torch.tensor([0.0, 0.16, 1.0], dtype=torch.float64)
    out = sensing_quality_(sq, 0.8, 1.0)
    assert out.data_ptr() == sq.data_ptr()
    torch.testing.assert_close(sq, torch.tensor([1.0, 0.5625, 0.0], dtype=torch.float64))


def test_sensing_broadcasts_over_batch_dimensions():
    sq = torch.tensor([[0.0, 0.16], [0.64, 0.04]], dtype=torch.float64).expand(3, 2, 2)
    expected = torch.tensor([[1.0, 0.5625], [0.0, 0.87890625]], dtype=torch.float64)
    torch.testing.assert_close(sensing_quality(sq, 0.8, 1.0), expected.expand(3, 2, 2))


# ---------------------------------------------------------------- distances and range graph
def test_pairwise_squared_distances_match_numpy():
    rng = np.random.default_rng(0)
    a = rng.uniform(-5, 5, (3, 4, 2))
    b = rng.uniform(-5, 5, (3, 6, 2))
    expected = ((a[:, :, None, :] - b[:, None, :, :]) ** 2).sum(-1)
    out = pairwise_sq_distances(torch.from_numpy(a), torch.from_numpy(b))
    assert out.shape == (3, 4, 6)
    np.testing.assert_allclose(out.numpy(), expected, rtol=1e-12)


def test_pairwise_squared_distance_of_a_point_to_itself_is_exactly_zero():
    p = torch.tensor([[3.3, 7.1], [0.1, 9.9]])
    assert torch.equal(pairwise_sq_distances(p, p).diagonal(), torch.zeros(2))


def test_range_graph_links_agents_at_exactly_comm_range_and_not_beyond():
    pos = torch.tensor([[0.0, 0.0], [2.0, 0.0], [4.5, 0.0]])
    adj = adjacency(pos, 2.0)
    expected = torch.tensor([[0, 1, 0], [1, 0, 0], [0, 0, 0]], dtype=torch.bool)
    assert adj.dtype == torch.bool
    assert torch.equal(adj, expected)
    assert not adjacency(pos, 1.999).any()


def test_range_graph_matches_numpy_distances_and_has_no_self_loops():
    rng = np.random.default_rng(1)
    pos = rng.uniform(0, 5, (16, 7, 2))
    dist = np.sqrt(((pos[:, :, None] - pos[:, None]) ** 2).sum(-1))
    expected = (dist <= 2.0) & ~np.eye(7, dtype=bool)
    adj = adjacency(torch.from_numpy(pos), 2.0)
    np.testing.assert_array_equal(adj.numpy(), expected)
    assert not adj.diagonal(dim1=-2, dim2=-1).any()


def test_laplacian_is_degree_minus_adjacency():
    g = nx.gnp_random_graph(6, 0.5, seed=3)
    a = nx.to_numpy_array(g, nodelist=range(6))
    lap = laplacian(_adj_tensor(g))
    assert lap.dtype == torch.float64
    np.testing.assert_array_equal(lap.numpy(), np.diag(a.sum(1)) - a)


# ---------------------------------------------------------------- lambda2 on known graphs
KNOWN_GRAPHS = [
    # (graph, lambda2 derived by hand)
    *[(nx.complete_graph(n), float(n)) for n in range(2, 9)],  # K_n: n
    *[(nx.path_graph(n), 2 * (1 - math.cos(math.pi / n))) for n in range(2, 9)],  # P_n
    *[(nx.cycle_graph(n), 2 * (1 - math.cos(2 * math.pi / n))) for n in range(3, 9)],  # C_n
    *[(nx.star_graph(n - 1), 1.0) for n in range(3, 9)],  # star: 1
    *[(nx.empty_graph(n), 0.0) for n in range(2, 9)],  # no edge
    (nx.disjoint_union(nx.complete_graph(3), nx.complete_graph(4)), 0.0),  # two parts
    (nx.empty_graph(1), 0.0),  # a single agent
]


@pytest.mark.parametrize("fn", [lambda2, lambda2_eig], ids=["lambda2", "lambda2_eig"])
@pytest.mark.parametrize(
    "graph, expected",
    KNOWN_GRAPHS,
    ids=[
        f"{g.number_of_nodes()}nodes-{g.number_of_edges()}edges-{i}"
        for i, (g, _) in enumerate(KNOWN_GRAPHS)
    ],
)
def test_lambda2_of_known_graphs_matches_closed_form(fn, graph, expected):
    value = fn(_adj_tensor(graph))
    assert value.dtype == torch.float64
    assert value.shape == ()
    assert value.item() == pytest.approx(expected, abs=1e-9)


def test_lambda2_of_a_single_agent_is_zero_and_it_is_connected():
    adj = torch.zeros(5, 1, 1, dtype=torch.bool)
    lam = lambda2(adj)
    assert torch.equal(lam, torch.zeros(5, dtype=torch.float64))
    assert is_connected(lam, 1).all()


# ---------------------------------------------------------------- lambda2 against networkx
@given(graphs(1, 8))
def test_lambda2_matches_networkx_laplacian_spectrum(graph):
    adj = _adj_tensor(graph)
    expected = _np_lambda2(graph)
    assert lambda2(adj).item() == pytest.approx(expected, abs=1e-9)
    assert lambda2_eig(adj).item() == pytest.approx(expected, abs=1e-9)


@given(graphs(1, 8))
def test_connectivity_from_lambda2_matches_networkx_is_connected(graph):
    n = graph.number_of_nodes()
    connected = is_connected(lambda2(_adj_tensor(graph)), n)
    assert connected.dtype == torch.bool
    assert bool(connected) == nx.is_connected(graph)


@pytest.mark.parametrize("n", range(1, 9))
def test_lambda2_of_a_batch_of_random_graphs_matches_networkx(n):
    rng = np.random.default_rng(100 + n)
    batch = [
        nx.gnp_random_graph(n, p, seed=int(rng.integers(1 << 30)))
        for p in np.linspace(0.1, 0.9, 48)
    ]
    adj = torch.stack([_adj_tensor(g) for g in batch]).view(6, 8, n, n)
    lam = lambda2(adj)
    assert lam.shape == (6, 8)
    expected = np.array([_np_lambda2(g) for g in batch]).reshape(6, 8)
    np.testing.assert_allclose(lam.numpy(), expected, atol=1e-9)
    conn = is_connected(lam, n).numpy()
    np.testing.assert_array_equal(conn, np.array([nx.is_connected(g) for g in batch]).reshape(6, 8))


@pytest.mark.parametrize("n", range(2, geometry.LOOKUP_MAX_AGENTS + 1))
def test_pair_indices_are_the_pairs_i_below_k_in_row_major_order(n):
    expected = torch.tensor(list(itertools.combinations(range(n), 2))).t()
    assert torch.equal(pair_indices(n), expected)


def test_edge_code_weights_edge_p_by_two_to_the_p():
    edges = torch.tensor([[1, 0, 1], [0, 1, 1], [0, 0, 0]], dtype=torch.bool)
    assert edge_code(edges).tolist() == [5, 6, 0]
    assert edge_code(edges.t(), dim=0).tolist() == [5, 6, 0]


@pytest.mark.parametrize("n", range(2, geometry.LOOKUP_MAX_AGENTS + 1))
def test_lambda2_table_entry_of_each_edge_code_matches_networkx(n):
    pairs = list(itertools.combinations(range(n), 2))
    table = lambda2_table(n)
    assert table.dtype == torch.float64
    assert table.shape == (2 ** len(pairs),)
    if n <= 4:
        codes = np.arange(2 ** len(pairs))
    else:
        codes = np.random.default_rng(n).integers(0, 2 ** len(pairs), 300)
        codes[:2] = [0, 2 ** len(pairs) - 1]  # empty and complete graphs
    for code in codes:
        edges = [pairs[p] for p in range(len(pairs)) if (int(code) >> p) & 1]
        assert table[int(code)].item() == pytest.approx(_np_lambda2(_graph(n, edges)), abs=1e-9)
    assert table[0].item() == 0.0
    assert table[-1].item() == pytest.approx(n, abs=1e-9)


@pytest.mark.parametrize("n", [0, 1, geometry.LOOKUP_MAX_AGENTS + 1])
def test_lambda2_table_refuses_team_sizes_it_does_not_hold(n):
    with pytest.raises(ValueError, match="n_agents"):
        lambda2_table(n)


def test_connected_threshold_is_strictly_above_1e_minus_6():
    lam = torch.tensor([0.0, -1e-12, 1e-7, 1e-6, 2e-6, 0.27], dtype=torch.float64)
    assert is_connected(lam, 4).tolist() == [False, False, False, False, True, True]
    assert is_connected(lam, 1).all()


@pytest.mark.parametrize("n", [1, 2, 5, 7, 16, 33, 64])
def test_graph_search_connected_equals_lambda2_test_and_networkx(n):
    gen = torch.Generator().manual_seed(n)
    # side chosen so that about half of the range graphs are connected at each size
    side = 2.0 * math.sqrt(n) * (0.85 if n < 10 else 0.62)
    positions = torch.rand(300, n, 2, generator=gen, dtype=torch.float64) * side
    adj = adjacency(positions, 2.0)
    fast = geometry.graph_connected(adj)
    slow = is_connected(lambda2_eig(adj), n)
    assert torch.equal(fast, slow)
    for b in range(0, 300, 7):
        graph = nx.from_numpy_array(adj[b].numpy().astype(np.int64))
        assert bool(fast[b]) == nx.is_connected(graph)
    if n > 2:
        assert 0.05 < fast.float().mean() < 0.95  # both outcomes are tested


@pytest.mark.parametrize("n", [2, 5, 16, 33])
def test_compiled_code_branches_of_the_search_equal_the_lambda2_test(n, monkeypatch):
    # the functional edges and fixed rounds torch.compile takes run eagerly too
    gen = torch.Generator().manual_seed(n)
    side = 2.0 * math.sqrt(n) * (0.85 if n < 10 else 0.62)
    positions = torch.rand(200, n, 2, generator=gen) * side
    expected = is_connected(lambda2_eig(adjacency(positions, 2.0)), n)
    edges = geometry.range_edges(positions.permute(2, 1, 0), 2.0)
    monkeypatch.setattr(torch.compiler, "is_compiling", lambda: True)
    compiled = geometry.range_edges(positions.permute(2, 1, 0), 2.0)
    assert compiled.dtype == torch.uint8 and torch.equal(compiled.bool(), edges)
    fixed = geometry.edges_connected(compiled, geometry.shift_pairs(n), n)
    assert torch.equal(fixed, expected)
    if n > 2:
        assert 0.05 < fixed.float().mean() < 0.95


@pytest.mark.parametrize("graphs", [64, 128])
def test_graph_search_of_two_agents_in_whole_words(graphs):
    # one pair: the edge indicators are a [1, B] view with B a whole number of 64-graph words
    gen = torch.Generator().manual_seed(graphs)
    positions = torch.rand(graphs, 2, 2, generator=gen) * 3.0
    near = (positions[:, 0] - positions[:, 1]).norm(dim=-1) <= 2.0
    assert 0 < near.sum() < graphs  # both outcomes
    assert torch.equal(geometry.graph_connected(adjacency(positions, 2.0)), near)


def test_graph_search_handles_chains_as_long_as_the_team():
    n = 40
    path = torch.zeros(n, n, dtype=torch.bool)
    idx = torch.arange(n - 1)
    path[idx, idx + 1] = path[idx + 1, idx] = True
    cut = path.clone()
    cut[n - 2, n - 1] = cut[n - 1, n - 2] = False  # the far end alone
    assert geometry.graph_connected(torch.stack([path, cut])).tolist() == [True, False]
    with pytest.MonkeyPatch.context() as patch:  # the fixed rounds of compiled code
        patch.setattr(torch.compiler, "is_compiling", lambda: True)
        assert geometry.graph_connected(torch.stack([path, cut])).tolist() == [True, False]


def test_bit_packing_round_trips_and_gives_each_graph_its_own_bit():
    bits = torch.rand(3, 130, generator=torch.Generator().manual_seed(0)) < 0.5
    words = geometry.pack_bits(bits)
    assert words.shape == (3, 3)
    assert torch.equal(geometry.unpack_bits(words, 130), bits)
    one = geometry.pack_bits(torch.eye(130, dtype=torch.bool))  # graph b alone, for each b
    for b in range(130):
        word = one[b, b // 64].item() & (2**64 - 1)  # as unsigned
        assert word.bit_count() == 1 and (one[b] != 0).sum() == 1
    lanes = [one[b, b // 64].item() for b in range(128)]
    assert len(set(lanes[:64])) == 64 and len(set(lanes[64:])) == 64  # distinct bits


@pytest.mark.parametrize("n", [2, 3, 4, 7, 16])
def test_range_edges_cover_every_pair_and_match_the_adjacency(n):
    positions = torch.rand(50, n, 2, generator=torch.Generator().manual_seed(n)) * 2.0 * n**0.5
    adj = adjacency(positions, 2.0)  # [B, N, N], from the same float32 positions
    pairs = geometry.shift_pairs(n)
    edges = geometry.range_edges(positions.permute(2, 1, 0), 2.0)  # [S N, B]
    assert edges.dtype == torch.bool and set(edges.view(torch.uint8).unique().tolist()) <= {0, 1}
    assert torch.equal(edges, adj[:, pairs[0], pairs[1]].t())
    seen = {tuple(sorted(p)) for p in pairs.t().tolist()}
    assert seen == {(i, k) for i in range(n) for k in range(i + 1, n)}


@pytest.mark.parametrize("n_agents", [1, 2, 4, 7, 9])
def test_reachability_matches_networkx_components_on_random_graphs(n_agents):
    rng = np.random.default_rng(n_agents)
    upper = np.triu(rng.uniform(size=(32, n_agents, n_agents)) < 0.25, 1)
    adj = upper | upper.transpose(0, 2, 1)
    reach = reachability(torch.from_numpy(adj)).numpy()
    for b in range(32):
        graph = nx.from_numpy_array(adj[b].astype(int))
        for i in range(n_agents):
            expected = sorted(nx.node_connected_component(graph, i))
            assert np.flatnonzero(reach[b, i]).tolist() == expected
