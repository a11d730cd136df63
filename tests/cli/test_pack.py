"""``dnarig pack``, ``dnarig unpack`` and ``dnarig bake``: files, exit codes, the replay of a
packed clip giving the baked curves bit for bit."""

from __future__ import annotations

import json

import numpy as np

from dnarig.anim.clip import Clip
from dnarig.cli import main
from dnarig.exchange.clip_files import read_clip, write_clip
from dnarig.rigs.demo_head import demo_head
from support.takes import llf_take


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_pack_unpack_lossless_and_bounded(tmp_path, capsys) -> None:
    names, values = llf_take()
    src = write_clip(Clip(60.0, names, values, "gui"), tmp_path / "take.csv")
    code, out, _ = run(capsys, "pack", str(src), "-o", str(tmp_path / "t.dnaclip"), "--json")
    summary = json.loads(out)
    assert code == 0 and summary["frames"] == 180 and summary["curves"] == 61 and summary["ratio"] > 1.5
    for suffix in ("json", "csv", "npz"):
        assert run(capsys, "unpack", str(tmp_path / "t.dnaclip"), "-o", str(tmp_path / f"back.{suffix}"))[0] == 0
        back = read_clip(tmp_path / f"back.{suffix}")
        assert back.fps == 60.0 and back.names == tuple(names) and np.array_equal(back.values, values)
    code, out, _ = run(capsys, "pack", str(src), "-o", str(tmp_path / "e.dnaclip"), "--error", "0.002")
    assert code == 0 and "error <= 0.002" in out
    lossy = read_clip(tmp_path / "e.dnaclip")
    assert np.abs(lossy.values.astype(np.float64) - values).max() <= 0.002


def test_bad_input_exit_codes(tmp_path, capsys) -> None:
    (tmp_path / "bad.dnaclip").write_bytes(b"DNACLIP\0\x01")
    code, _, err = run(capsys, "unpack", str(tmp_path / "bad.dnaclip"), "-o", str(tmp_path / "x.json"))
    assert code == 1 and err.count("\n") == 1 and "bad.dnaclip: offset 0: truncated" in err
    assert not (tmp_path / "x.json").exists()
    try:
        main(["pack", str(tmp_path / "bad.dnaclip"), "-o", str(tmp_path / "x.zip")])
    except SystemExit as exc:
        assert exc.code == 2


def test_bake_replays_packed_controls_bit_for_bit(tmp_path, capsys) -> None:
    import dnarig
    dna_path = tmp_path / "head.dna"
    dnarig.write(demo_head(), dna_path)
    rig = dnarig.Rig(demo_head())
    names = rig.gui_names[:20]
    t = np.linspace(0, 2, 50, dtype=np.float32)[:, None]
    write_clip(Clip(30.0, names, np.cos(t * (1 + np.arange(20))) ** 2, "gui"), tmp_path / "c.npz")
    assert run(capsys, "pack", str(tmp_path / "c.npz"), "-o", str(tmp_path / "c.dnaclip"), "-q")[0] == 0
    for name in ("c.npz", "c.dnaclip"):
        code, out, _ = run(capsys, "bake", str(tmp_path / name), "--dna", str(dna_path), "-o",
                           str(tmp_path / f"{name}.baked.npz"), "--json")
        assert code == 0 and json.loads(out)["shapes"]["joints"] == [50, len(rig.joint_names), 9]
    a, b = (np.load(tmp_path / f"{n}.baked.npz") for n in ("c.npz", "c.dnaclip"))
    assert set(a.files) == {"joints", "blend_shapes", "animated_maps", "joint_names", "blend_shape_names",
                            "animated_map_names", "fps"}
    for key in ("joints", "blend_shapes", "animated_maps"):
        assert np.array_equal(a[key].view(np.uint32), b[key].view(np.uint32))
    assert np.abs(a["blend_shapes"]).max() > 0.05
