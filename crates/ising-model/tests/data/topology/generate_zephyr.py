# Writes the Zephyr reference graphs and one Chimera-in-Zephyr sublattice table into this
# folder (dwave-networkx 0.8.19): `python generate_zephyr.py`.
import os, itertools
import dwave_networkx as dnx

OUT = os.path.dirname(os.path.abspath(__file__))
for m, t in [(1, 4), (2, 4), (3, 2), (4, 4), (12, 4)]:
    G = dnx.zephyr_graph(m, t)
    edges = sorted(tuple(sorted(e)) for e in G.edges)
    nodes = sorted(G.nodes)
    stem = f"zephyr_{m}x{t}"
    with open(os.path.join(OUT, stem + ".edges"), "w") as f:
        f.write("".join(f"{u} {v}\n" for u, v in edges))
    with open(os.path.join(OUT, stem + ".nodes"), "w") as f:
        f.write("".join(f"{n}\n" for n in nodes))
    degs = [d for _, d in G.degree]
    print(stem, len(nodes), len(edges), "deg", min(degs), max(degs), "range", nodes[0], nodes[-1])

# Every sublattice mapping of chimera(2, 3, 4) into zephyr(2, 4) (tile 4 = tile 4: the
# "single" family with offsets (t, y, x, k0, k1)), one per line: the offset, then the image
# of Chimera qubits 0..47.
source = dnx.chimera_graph(2, 3, 4)
target = dnx.zephyr_graph(2, 4)
with open(os.path.join(OUT, "chimera_2x3x4_in_zephyr_2x4.mappings"), "w") as f:
    count = 0
    for mapping in dnx.zephyr_sublattice_mappings(source, target):
        _, y, x, k0, k1 = mapping.offset
        image = [mapping(q) for q in range(48)]
        f.write(f"{y} {x} {k0} {k1}: " + " ".join(map(str, image)) + "\n")
        count += 1
    print("chimera(2, 3, 4) -> zephyr(2, 4) mappings:", count)
