#!/usr/bin/env python3
"""Regenerate the hostile-input corpus from valid.vt3d / valid.vtu (an 8-cell
aggregate from `spheroid init --cells 10`). Each file is one kind of damage;
tests/hostile.rs runs every one through the CLI and expects exit code 2."""
import os, random, re

here = os.path.dirname(os.path.abspath(__file__))
os.chdir(here)
vt3d = open("valid.vt3d").read()
vtu = open("valid.vtu").read()

def w(name, text, binary=False):
    with open(name, "wb" if binary else "w") as f:
        f.write(text)

lines = vt3d.split("\n")
blocks = vt3d.split("\n\n")  # header, box, vertices, edges, faces, cells

def vt3d_with(block, fn):
    b = list(blocks)
    b[block] = fn(b[block])
    return "\n\n".join(b)

def first_line(fn):
    def g(block):
        ls = block.split("\n")
        ls[0] = fn(ls[0])
        return "\n".join(ls)
    return g

# --- .vt3d ---
w("empty.vt3d", "")
w("truncated.vt3d", vt3d[: len(vt3d) // 2])
w("huge_counts.vt3d", vt3d_with(0, lambda h: "1000000000000000\t34\t26\t8\t"))
w("negative_count.vt3d", vt3d_with(0, lambda h: "-17\t34\t26\t8\t"))
w("zero_counts.vt3d", "0\t0\t0\t0\n\n4\t4\t4\n")
w("negative_index.vt3d", vt3d_with(3, first_line(lambda l: "-3\t16")))
w("zero_index.vt3d", vt3d_with(3, first_line(lambda l: "0\t16")))
w("out_of_range_index.vt3d", vt3d_with(4, first_line(lambda l: "3\t1\t2\t-99999")))
w("huge_index.vt3d", vt3d_with(4, first_line(lambda l: "3\t1\t2\t-99999999999999999999")))
w("nan_coordinate.vt3d", vt3d_with(2, first_line(lambda l: "nan\t0.1\t0.2")))
w("inf_coordinate.vt3d", vt3d_with(2, first_line(lambda l: "0.1\tinf\t0.2")))
w("huge_face_size.vt3d", vt3d_with(4, first_line(lambda l: "4000000000\t1\t2\t-3")))
w("short_face_line.vt3d", vt3d_with(4, first_line(lambda l: "5\t1\t2\t-3")))
# a cell missing one of its faces: open
w("open_cell.vt3d", vt3d_with(5, first_line(lambda l: "4\t1\t2\t3\t4")))
# every face of the first cell with its sign flipped: inside out
w("inside_out_cell.vt3d", vt3d_with(5, first_line(
    lambda l: "\t".join([l.split()[0]] + [str(-int(x)) for x in l.split()[1:]]))))
w("duplicate_face.vt3d", vt3d_with(5, first_line(lambda l: "6\t1\t2\t3\t4\t5\t5")))
w("degenerate_edge.vt3d", vt3d_with(3, first_line(lambda l: "6\t6")))
w("wrong_type.vt3d", vt3d_with(0, lambda h: "seventeen\t34\t26\t8\t"))
w("float_index.vt3d", vt3d_with(3, first_line(lambda l: "6.5\t16")))
w("extra_block.vt3d", vt3d + "\n\n1 2 3\n")
w("missing_blocks.vt3d", "\n\n".join(blocks[:3]))
rng = random.Random(7)
w("binary_garbage.vt3d", bytes(rng.randrange(256) for _ in range(4096)), binary=True)
w("not_utf8.vt3d", vt3d.encode()[:200] + b"\xff\xfe\xfd" + vt3d.encode()[200:], binary=True)

# --- .vtu ---
w("empty.vtu", "")
w("truncated.vtu", vtu[: len(vtu) // 2])
w("binary_garbage.vtu", bytes(rng.randrange(256) for _ in range(4096)), binary=True)
w("not_xml.vtu", "this is not a VTK file\n")
w("huge_counts.vtu", vtu.replace('NumberOfPoints="17"', 'NumberOfPoints="100000000000000"'))
w("count_mismatch.vtu", vtu.replace('NumberOfCells="8"', 'NumberOfCells="9"'))
w("nan_coordinate.vtu", vtu.replace("0.024242485939819314", "nan", 1))
w("inf_coordinate.vtu", vtu.replace("0.024242485939819314", "-inf", 1))
w("negative_index.vtu", vtu.replace("\n        5 3 0 1 2 4", "\n        5 3 0 -1 2 4", 1))
w("out_of_range_index.vtu", vtu.replace("\n        5 3 0 1 2 4", "\n        5 3 0 1000 2 4", 1))
w("huge_face_count.vtu", vtu.replace("\n        5 3 0 1 2 4", "\n        2000000000 3 0 1 2 4", 1))
w("offsets_beyond_data.vtu", vtu.replace("24 41 79 110 134 172 189 220", "24 41 79 110 134 172 189 2200"))
w("decreasing_offsets.vtu", vtu.replace("24 41 79 110 134 172 189 220", "24 41 79 11 134 172 189 220"))
w("wrong_type.vtu", vtu.replace("0.024242485939819314", "abc", 1))
w("wrong_cell_type.vtu", vtu.replace("42 42 42 42 42 42 42 42", "42 42 42 12 42 42 42 42"))
w("missing_faces.vtu", re.sub(r'<DataArray type="Int32" Name="faces".*?</DataArray>', "", vtu, flags=re.S))
# the first cell's first face listed twice (its count raised by one)
w("duplicate_face.vtu", vtu.replace("\n        5 3 0 1 2 4", "\n        6 3 0 1 2 3 0 1 2 4", 1)
  .replace("24 41 79 110 134 172 189 220", "28 45 83 114 138 176 193 224"))
w("bad_base64.vtu", vtu.replace('format="ascii">\n        0.0242', 'format="binary">\n        !!!!not base64!!!!\n 0.0242', 1))

# --- .toml ---
w("syntax_error.toml", "seed = 1\n[mesh\ncells = 50\n")
w("truncated.toml", 'seed = 1\n[mesh]\ninitial = "gener')
w("unknown_key.toml", "seed = 1\n[mechanics]\nkapa_v = 100.0\n")
w("unknown_section.toml", "[nonsense]\nx = 1\n")
w("wrong_type.toml", '[mesh]\ncells = "many"\n')
w("negative_cells.toml", "[mesh]\ncells = -5\n")
w("zero_dt.toml", "[integrator]\ndt = 0.0\n")
w("negative_dt.toml", "[integrator]\ndt = -1e-3\n")
w("nan_value.toml", "[mechanics]\nkappa_v = nan\n")
w("inf_value.toml", "[integrator]\ndt = inf\n")
w("huge_integer.toml", "seed = 99999999999999999999999\n")
w("bad_enum.toml", '[integrator]\nkind = "rk4"\n')
w("bad_profile.toml", '[proliferation]\nprofile = "linear"\n')
w("mesh_missing.toml", '[mesh]\ninitial = "does_not_exist.vt3d"\n')
w("mesh_is_directory.toml", '[mesh]\ninitial = "a_directory.vt3d"\n')
w("mesh_garbage.toml", '[mesh]\ninitial = "binary_garbage.vt3d"\n')
w("mesh_inside_out.toml", '[mesh]\ninitial = "inside_out_cell.vt3d"\n')
w("mesh_bad_vtu.toml", '[mesh]\ninitial = "negative_index.vtu"\n')
w("mesh_wrong_extension.toml", '[mesh]\ninitial = "make_corpus.py"\n')
w("binary_garbage.toml", bytes(rng.randrange(256) for _ in range(2048)), binary=True)
w("array_for_table.toml", "mesh = [1, 2, 3]\n")
w("duplicate_key.toml", "seed = 1\nseed = 2\n")
w("too_many_cells.toml", "[mesh]\ncells = 10000000\n")

# --- checkpoints (named *.ckpt here; the test copies each into a run folder) ---
w("json.ckpt", '{"config": {"seed": 1}}')
w("empty.ckpt", "")
w("binary_garbage.ckpt", bytes(rng.randrange(256) for _ in range(4096)), binary=True)
w("header_only.ckpt", b"SPHEROID-CKPT-1\n" + (10**9).to_bytes(8, "little") + bytes(8), binary=True)
