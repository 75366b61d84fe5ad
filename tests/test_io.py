"""Views files, mask files and the PNG export (lfsim.io, docs/formats.md)."""

import json
import os
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

import lfsim
from lfsim import io
from lfsim.drive_levels import DriveCalibration
from lfsim.masks import Masks


# --------------------------------------------------------------------------- helpers
def _views(rng, display, n=3):
    H, W = display.shape
    v = rng.random((n, H, W, 3), dtype=np.float32) * 4.0
    # values whose float32 bits a lossy or half-float path would change
    v[0, 0, 0] = [np.float32(1e-30), np.float32(3.4e38), np.float32(1.0 + 2.0 ** -23)]
    v[-1, -1, -1] = [0.0, np.nextafter(np.float32(0), np.float32(1)), np.float32(np.pi)]
    return v


def _eyes(n):
    x = np.linspace(-0.1, 0.1, n) + 1.0 / 3.0 * 1e-3       # not exactly representable in float32
    return np.stack([x, np.full(n, 0.0123456789), np.full(n, 0.75 + 1e-9)], axis=1)


def _masks(rng, display, T=3, eyes=None):
    H, W = display.shape
    front = rng.random((T, H, W, 3), dtype=np.float32)
    rear = rng.random((T, H, W, 3), dtype=np.float32)
    front[0, 0, 0] = [0.0, 1.0, np.nextafter(np.float32(1), np.float32(0))]
    return Masks(front, rear, display, _eyes(2) if eyes is None else eyes, beta=0.1234567891011,
                 frame_rate_hz=120.0, method="exact", iterations=17,
                 extra={"seed": 3, "energy": [3.5, 2.25], "note": "ü"})


def _read_all(path):
    """Independent reader (OpenImageIO directly): [(spec, pixels)] of every part."""
    inp = oiio.ImageInput.open(str(path))
    parts, i = [], 0
    while inp.seek_subimage(i, 0):
        spec = oiio.ImageSpec(inp.spec())
        parts.append((spec, inp.read_image(i, 0, 0, spec.nchannels, spec.format)))
        i += 1
    inp.close()
    return parts


def _rewrite(src, dst, *, header=None, parts=None, fmt=None):
    """Copy an EXR with OpenImageIO, editing the JSON header / the part list / the pixel type."""
    old = _read_all(src)
    if parts is not None:
        old = parts(old)
    specs = []
    for i, (spec, _) in enumerate(old):
        s = oiio.ImageSpec(spec)
        if fmt is not None:
            s.set_format(fmt)
        if i == 0 and header is not None:
            h = json.loads(old[0][0].getattribute("lfsim:header"))
            s.attribute("lfsim:header", json.dumps(header(h)))
        specs.append(s)
    out = oiio.ImageOutput.create(str(dst))
    assert out.open(str(dst), specs)
    for i, (_, pix) in enumerate(old):
        if i:
            assert out.open(str(dst), specs[i], "AppendSubimage")
        assert out.write_image(pix.astype(np.float32 if fmt is None else np.float16))
    out.close()
    return dst


# --------------------------------------------------------------------------- views files
def test_views_roundtrip_bit_exact(tmp_path, rng, small_display):
    v, e = _views(rng, small_display), _eyes(3)
    meta = {"spp": 256, "noise_rel": [0.01, 0.02, 0.015], "scene": "three-planes"}
    p = lfsim.save_views(tmp_path / "v.exr", v, e, small_display, meta=meta)
    v2, e2, d2 = lfsim.load_views(p)
    assert v2.dtype == np.float32 and v2.shape == v.shape
    assert np.array_equal(v2.view(np.uint32), v.view(np.uint32))      # bit-exact
    assert e2.dtype == np.float64 and np.array_equal(e2, e)           # float64 eyes exact via JSON
    assert d2 == small_display and d2.name == small_display.name
    assert d2.window_offset == small_display.window_offset and d2.panel_size == (1920, 1080)
    h = io.read_views_meta(p)
    assert h["format"] == "lfsim-views" and h["version"] == io.VIEWS_VERSION
    assert h["meta"] == meta and h["count"] == 3 and h["software_version"] == lfsim.__version__
    assert h["parts"] == ["view/0000", "view/0001", "view/0002"]


def test_views_file_is_plain_multipart_exr(tmp_path, rng, small_display):
    """Other tools see N float32 RGB parts named view/<i> with the header on part 0."""
    v = _views(rng, small_display, n=2)
    p = lfsim.save_views(tmp_path / "v.exr", v, _eyes(2), small_display)
    parts = _read_all(p)
    assert len(parts) == 2
    for i, (spec, pix) in enumerate(parts):
        assert spec.getattribute("name") == f"view/{i:04d}"
        assert spec.format == oiio.FLOAT and tuple(spec.channelnames) == ("R", "G", "B")
        assert np.array_equal(pix, v[i])
    assert parts[0][0].getattribute("lfsim:format") == "lfsim-views"
    assert parts[0][0].getattribute("lfsim:version") == 1


def _exr_headers(path):
    """Raw OpenEXR part headers ({attribute name: (type name, bytes)}), parsed from the file's
    bytes per the OpenEXR file layout (magic, version, headers each ended by a NUL byte, the
    multi-part header list ended by an empty header): independent of OpenImageIO and lfsim."""
    import struct

    b = Path(path).read_bytes()
    assert b[:4] == b"\x76\x2f\x31\x01"
    multipart = bool(struct.unpack("<I", b[4:8])[0] & 0x1000)
    i, headers = 8, []
    while True:
        h = {}
        while b[i] != 0:
            j = b.index(b"\0", i)
            name = b[i:j].decode()
            k = b.index(b"\0", j + 1)
            typ = b[j + 1:k].decode()
            size = struct.unpack("<i", b[k + 1:k + 5])[0]
            h[name] = (typ, b[k + 5:k + 5 + size])
            i = k + 5 + size
        i += 1
        headers.append(h)
        if not multipart or b[i] == 0:
            return headers


def _stringvector(raw):
    out, i = [], 0
    while i < len(raw):
        n = int.from_bytes(raw[i:i + 4], "little")
        out.append(raw[i + 4:i + 4 + n].decode())
        i += 4 + n
    return out


@pytest.mark.parametrize("eyes, names", [
    (lfsim.eyes_from_head([0.0, 0.0, 0.75]), ["left", "right"]),                 # a stereo pair
    (lfsim.eyes_from_head([0.0, 0.0, 0.75])[::-1], ["right", "left"]),           # stored right first
    (np.array([[0.0, 0.0, 0.7], [0.0, 0.02, 0.7], [0.01, 0.0, 0.6]]), ["view0000", "view0001", "view0002"]),
])
def test_views_file_has_openexr_multiview_attributes(tmp_path, rng, small_display, eyes, names):
    """Stereo-aware tools read the OpenEXR multi-view convention: a ``view`` string attribute in
    each part's header and the ``multiView`` string vector listing all views."""
    n = len(names)
    p = lfsim.save_views(tmp_path / "v.exr", _views(rng, small_display, n=n), eyes, small_display)
    for i, (spec, _) in enumerate(_read_all(p)):                               # OpenImageIO's view
        assert spec.getattribute("view") == names[i]
        assert tuple(spec.getattribute("multiView")) == tuple(names)
    headers = _exr_headers(p)                                                  # the file's bytes
    assert len(headers) == n
    for i, h in enumerate(headers):
        assert h["view"] == ("string", names[i].encode())
        assert h["multiView"][0] == "stringvector" and _stringvector(h["multiView"][1]) == names
        assert h["name"] == ("string", f"view/{i:04d}".encode())
    assert np.array_equal(lfsim.load_views(p)[1], eyes)                        # still reads back


@pytest.mark.parametrize("compression", io.LOSSLESS_COMPRESSIONS)
def test_views_all_lossless_compressions_exact(tmp_path, rng, small_display, compression):
    v = _views(rng, small_display, n=1)
    p = lfsim.save_views(tmp_path / "v.exr", v, _eyes(1), small_display, compression=compression)
    assert np.array_equal(lfsim.load_views(p)[0].view(np.uint32), v.view(np.uint32))


def test_save_views_rejects_bad_input(tmp_path, rng, small_display):
    v, e = _views(rng, small_display, n=2), _eyes(2)
    p = tmp_path / "v.exr"
    with pytest.raises(ValueError, match=r"shape \(N, 48, 64, 3\)"):
        lfsim.save_views(p, v[:, :, :10], e, small_display)
    with pytest.raises(ValueError, match="2 views but 3 eye points"):
        lfsim.save_views(p, v, _eyes(3), small_display)
    bad = v.copy(); bad[1, 3, 3, 0] = np.nan
    with pytest.raises(ValueError, match=r"views\[1\] contains non-finite"):
        lfsim.save_views(p, bad, e, small_display)
    bad = v.copy(); bad[1, 3, 3, 0] = -0.5
    with pytest.raises(ValueError, match=r"views\[1\] contains negative"):
        lfsim.save_views(p, bad, e, small_display)
    with pytest.raises(ValueError, match="behind the display"):
        lfsim.save_views(p, v, [[0, 0, 0.7], [0, 0, -0.1]], small_display)
    with pytest.raises(ValueError, match="lossless"):
        lfsim.save_views(p, v, e, small_display, compression="dwaa")
    with pytest.raises(ValueError, match="'meta' is not JSON"):
        lfsim.save_views(p, v, e, small_display, meta={"x": object()})
    with pytest.raises(ValueError, match="'meta' is not JSON"):
        lfsim.save_views(p, v, e, small_display, meta={"x": float("nan")})
    assert not p.exists() and os.listdir(tmp_path) == []


# --------------------------------------------------------------------------- mask files
def test_masks_roundtrip_bit_exact_with_metadata(tmp_path, rng, small_display):
    m = _masks(rng, small_display, T=3)
    p = lfsim.save_masks(tmp_path / "m.exr", m)
    m2 = lfsim.load_masks(p)
    assert np.array_equal(m2.front.view(np.uint32), m.front.view(np.uint32))
    assert np.array_equal(m2.rear.view(np.uint32), m.rear.view(np.uint32))
    assert m2.display == m.display and np.array_equal(m2.eyes, m.eyes)
    assert (m2.beta, m2.frame_rate_hz, m2.method, m2.iterations) == (m.beta, 120.0, "exact", 17)
    assert m2.extra == m.extra and m2.rank == 3


def test_masks_header_tells_the_driver_what_goes_where(tmp_path, rng, small_display):
    m = _masks(rng, small_display, T=2)
    p = lfsim.save_masks(tmp_path / "m.exr", m)
    h = io.read_masks_meta(p)
    assert h["format"] == "lfsim-masks" and h["version"] == io.MASKS_VERSION
    assert h["rank"] == 2 and h["bit_depth"] == 8 and h["frame_rate_hz"] == 120.0
    assert h["cycle_hz"] == pytest.approx(60.0)
    assert h["beta_paper"] == pytest.approx(m.beta * 2, rel=1e-15)     # paper: Σ_t F G ≈ β_p L
    assert h["display"]["refresh_hz"] == 144.0 and h["display"]["window_offset"] == [928, 516]
    assert h["software_version"] == lfsim.__version__
    order = [(q["name"], q["panel"], q["subframe"]) for q in h["parts"]]
    assert order == [("front/0", "front", 0), ("rear/0", "rear", 0), ("front/1", "front", 1), ("rear/1", "rear", 1)]
    # the EXR parts really are in that order, with per-part panel / sub-frame attributes
    parts = _read_all(p)
    for (name, panel, t), (spec, pix) in zip(order, parts):
        assert spec.getattribute("name") == name
        assert spec.getattribute("lfsim:panel") == panel and spec.getattribute("lfsim:subframe") == t
        assert np.array_equal(pix, getattr(m, panel)[t])


def test_read_meta_reads_no_pixels(tmp_path, rng, small_display, monkeypatch):
    pm = lfsim.save_masks(tmp_path / "m.exr", _masks(rng, small_display))
    pv = lfsim.save_views(tmp_path / "v.exr", _views(rng, small_display, 2), _eyes(2), small_display)

    def boom(*a, **k):
        raise AssertionError("pixels read")
    monkeypatch.setattr(io, "_read_part", boom)
    assert io.read_masks_meta(pm)["rank"] == 3
    assert io.read_views_meta(pv)["count"] == 2
    with pytest.raises(AssertionError):
        lfsim.load_masks(pm)


def test_save_masks_rejects_bad_input(tmp_path, rng, small_display):
    m = _masks(rng, small_display)
    with pytest.raises(ValueError, match="'extra' is not JSON"):
        lfsim.save_masks(tmp_path / "m.exr", m.copy(extra={"a": {1, 2}}))
    with pytest.raises(ValueError, match="'extra' is not JSON"):
        lfsim.save_masks(tmp_path / "m.exr", m.copy(extra={"a": [np.float64("inf")]}))
    with pytest.raises(TypeError, match="lfsim.Masks"):
        lfsim.save_masks(tmp_path / "m.exr", m.front)
    bad = m.copy()
    bad.front[0, 0, 0, 0] = 1.5          # mutated after construction: save re-validates
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        lfsim.save_masks(tmp_path / "m.exr", bad)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("value, match", [
    (np.nan, r"masks.front contains non-finite values"), (np.inf, r"masks.front contains non-finite values"),
    (-np.inf, r"masks.front contains non-finite values"), (1.5, r"masks.front must lie in \[0, 1\], got \[0, 1.5\]"),
    (-0.25, r"masks.front must lie in \[0, 1\], got \[-0.25, 1\]")])
def test_masks_validation_names_the_layer_and_the_fault(rng, small_display, value, match):
    m = _masks(rng, small_display)
    front = m.front.copy()
    front[0, 0, 0, :] = 0.0, 1.0, 0.5
    front[-1, -1, -1, -1] = value                 # the last value: a check that stops early misses it
    with pytest.raises(ValueError, match=match):
        Masks(front=front, rear=m.rear, display=small_display, eyes=m.eyes)


# --------------------------------------------------------------------------- atomic writes
@pytest.mark.parametrize("kind", ["masks", "views"])
def test_interrupted_write_keeps_old_file(tmp_path, rng, small_display, monkeypatch, kind):
    p = tmp_path / "out.exr"
    if kind == "masks":
        old, new = _masks(rng, small_display), _masks(rng, small_display, T=2)
        lfsim.save_masks(p, old)
        save = lambda: lfsim.save_masks(p, new)                   # noqa: E731
    else:
        old, new = _views(rng, small_display), _views(rng, small_display)
        lfsim.save_views(p, old, _eyes(3), small_display)
        save = lambda: lfsim.save_views(p, new, _eyes(3), small_display)   # noqa: E731
    before = p.read_bytes()

    real, calls = io._write_part, []

    def failing(out, path, spec, pixels, first):                  # dies after the first part
        calls.append(spec.getattribute("name"))
        if len(calls) == 2:
            raise KeyboardInterrupt("simulated crash mid-write")
        return real(out, path, spec, pixels, first)
    monkeypatch.setattr(io, "_write_part", failing)
    with pytest.raises(KeyboardInterrupt):
        save()
    assert len(calls) == 2
    assert p.read_bytes() == before
    assert os.listdir(tmp_path) == ["out.exr"]                    # temp file cleaned up
    monkeypatch.setattr(io, "_write_part", real)
    if kind == "masks":
        assert np.array_equal(lfsim.load_masks(p).front, old.front)
    else:
        assert np.array_equal(lfsim.load_views(p)[0], old)


def test_numpy_metadata_is_stored_as_json(tmp_path, rng, small_display):
    m = _masks(rng, small_display, T=1)
    m.extra = {"energy": np.array([0.5, 0.25], np.float32), "seed": np.int64(4), "ok": np.bool_(True)}
    m2 = lfsim.load_masks(lfsim.save_masks(tmp_path / "m.exr", m))
    assert m2.extra == {"energy": [0.5, 0.25], "seed": 4, "ok": True}
    assert type(m2.extra["seed"]) is int


def test_write_to_non_exr_name(tmp_path, rng, small_display):
    """The writer picks OpenEXR itself, whatever the suffix."""
    m = _masks(rng, small_display, T=1)
    p = lfsim.save_masks(tmp_path / "masks.lfm", m)
    assert np.array_equal(lfsim.load_masks(p).rear, m.rear)


# --------------------------------------------------------------------------- bad files
def test_missing_and_foreign_files(tmp_path, rng, small_display):
    with pytest.raises(io.MissingFileError, match="nope.exr: no such file") as ei:
        lfsim.load_masks(tmp_path / "nope.exr")
    assert isinstance(ei.value, ValueError) and isinstance(ei.value, FileNotFoundError)
    txt = tmp_path / "notes.exr"
    txt.write_text("hello")
    with pytest.raises(ValueError, match="notes.exr: not an image file"):
        lfsim.load_views(txt)
    plain = tmp_path / "plain.exr"
    out = oiio.ImageOutput.create(str(plain))
    out.open(str(plain), oiio.ImageSpec(4, 4, 3, oiio.FLOAT))
    out.write_image(np.zeros((4, 4, 3), np.float32))
    out.close()
    with pytest.raises(ValueError, match="plain.exr: not an lfsim file"):
        io.read_masks_meta(plain)
    with pytest.raises(ValueError, match="is a folder"):
        lfsim.load_masks(tmp_path)


def test_wrong_kind_of_lfsim_file(tmp_path, rng, small_display):
    pv = lfsim.save_views(tmp_path / "v.exr", _views(rng, small_display, 2), _eyes(2), small_display)
    pm = lfsim.save_masks(tmp_path / "m.exr", _masks(rng, small_display))
    with pytest.raises(ValueError, match=r"v.exr: field 'format' is 'lfsim-views' \(a views file\), expected 'lfsim-masks'"):
        lfsim.load_masks(pv)
    with pytest.raises(ValueError, match=r"m.exr: field 'format' is 'lfsim-masks' \(a mask file\)"):
        lfsim.load_views(pm)


def test_newer_version_is_refused(tmp_path, rng, small_display, monkeypatch):
    p = tmp_path / "m.exr"
    monkeypatch.setattr(io, "MASKS_VERSION", 2)      # a file from a future lfsim
    lfsim.save_masks(p, _masks(rng, small_display))
    monkeypatch.setattr(io, "MASKS_VERSION", 1)
    with pytest.raises(ValueError, match=r"m.exr: field 'version' = 2 is newer .* up to version 1"):
        lfsim.load_masks(p)
    with pytest.raises(ValueError, match="field 'version' = 2"):
        io.read_masks_meta(p)


def _edit(key, value=None, delete=False):
    def f(h):
        if delete:
            del h[key]
        else:
            h[key] = value
        return h
    return f


@pytest.mark.parametrize("edit, message", [
    (_edit("eyes_m", delete=True), r"missing field\(s\) \['eyes_m'\]"),
    (_edit("version", "1"), "field 'version' must be a positive integer"),
    (_edit("version", 0), "field 'version' must be a positive integer"),
    (_edit("width", 65), r"fields 'width'/'height' = 65x48 disagree"),
    (_edit("rank", 2), "field 'parts' does not describe"),
    (_edit("rank", 0), "field 'rank' must be an integer >= 1"),
    (_edit("beta", -1.0), "beta must be positive"),
    (_edit("bit_depth", 10), "field 'bit_depth' = 10 disagrees"),
    (_edit("eyes_m", [[0, 0, -1]]), "field 'eyes_m'.* behind the display"),
    (_edit("eyes_m", "left"), "field 'eyes_m'"),
    (_edit("extra", [1]), "field 'extra' must be an object"),
    (_edit("channels", ["Y"]), "field 'channels'"),
    (lambda h: {**h, "display": {**h["display"], "width": 32}}, "disagree with the display geometry 32x48"),
    (lambda h: {**h, "display": {**h["display"], "pitch_m": -1}}, "field 'display'.*pitch_m"),
    (lambda h: {**h, "display": {**h["display"], "zoom": 2}}, r"field 'display'.*unknown display field\(s\) \['zoom'\]"),
])
def test_corrupt_mask_headers(tmp_path, rng, small_display, edit, message):
    p = lfsim.save_masks(tmp_path / "m.exr", _masks(rng, small_display, T=3))
    q = _rewrite(p, tmp_path / "bad.exr", header=edit)
    with pytest.raises(ValueError, match="bad.exr: .*" + message):
        lfsim.load_masks(q)


def test_corrupt_mask_parts(tmp_path, rng, small_display):
    p = lfsim.save_masks(tmp_path / "m.exr", _masks(rng, small_display, T=2))
    q = _rewrite(p, tmp_path / "short.exr", parts=lambda ps: ps[:3])
    with pytest.raises(ValueError, match="short.exr: file has 3 parts, header lists 4"):
        lfsim.load_masks(q)
    q = _rewrite(p, tmp_path / "half.exr", fmt="half")
    with pytest.raises(ValueError, match="half.exr: part 'front/0' stores half, expected float"):
        lfsim.load_masks(q)

    def swap(ps):                                   # rear/0 first (header kept on part 0)
        first = oiio.ImageSpec(ps[1][0])
        first.attribute("lfsim:header", ps[0][0].getattribute("lfsim:header"))
        return [(first, ps[1][1]), ps[0]] + ps[2:]
    q = _rewrite(p, tmp_path / "swap.exr", parts=swap)
    with pytest.raises(ValueError, match="swap.exr: part 0 is named 'rear/0', header says 'front/0'"):
        lfsim.load_masks(q)


def test_corrupt_views_file(tmp_path, rng, small_display):
    p = lfsim.save_views(tmp_path / "v.exr", _views(rng, small_display, 2), _eyes(2), small_display)
    q = _rewrite(p, tmp_path / "n.exr", header=_edit("count", 3))
    with pytest.raises(ValueError, match="n.exr: field 'parts' must list 3 part names"):
        lfsim.load_views(q)
    q = _rewrite(p, tmp_path / "e.exr", header=lambda h: {**h, "eyes_m": h["eyes_m"][:1]})
    with pytest.raises(ValueError, match="e.exr: field 'eyes_m' has 1 eye points for 2 views"):
        lfsim.load_views(q)
    def negative(ps):
        pix = ps[1][1].copy()
        pix[2, 3, 1] = -0.25
        return [ps[0], (ps[1][0], pix)]
    q = _rewrite(p, tmp_path / "neg.exr", parts=negative)
    with pytest.raises(ValueError, match="neg.exr: views contain negative values"):
        lfsim.load_views(q)
    q = _rewrite(p, tmp_path / "j.exr", header=lambda h: h)
    h = json.loads(_read_all(q)[0][0].getattribute("lfsim:header"))
    assert h["count"] == 2 and lfsim.load_views(q)[0].shape == (2, 48, 64, 3)   # the helper itself is faithful


# --------------------------------------------------------------------------- PNG export
def _read_png(path):
    inp = oiio.ImageInput.open(str(path))
    spec = inp.spec()
    pix = inp.read_image(0, 0, 0, spec.nchannels, spec.format)
    inp.close()
    return spec, pix


@pytest.mark.parametrize("bits, dtype", [(8, np.uint8), (16, np.uint16)])
def test_png_export_linear(tmp_path, rng, small_display, bits, dtype):
    m = _masks(rng, small_display, T=2)
    paths = lfsim.export_masks_png(m, tmp_path / "png", bits=bits)
    names = [q.name for q in paths]
    assert names == ["front_t0.png", "rear_t0.png", "front_t1.png", "rear_t1.png", "manifest.json"]
    top = 2 ** bits - 1
    for q in paths[:-1]:
        panel, t = q.stem.split("_t")
        spec, pix = _read_png(q)
        assert pix.dtype == dtype and pix.shape == (48, 64, 3) and spec.nchannels == 3
        ref = np.floor(getattr(m, panel)[int(t)].astype(np.float64) * top + 0.5)    # round half up
        assert np.array_equal(pix.astype(np.int64), ref.astype(np.int64))
        assert np.max(np.abs(pix / top - getattr(m, panel)[int(t)])) <= 0.5 / top + 1e-7
    man = json.loads(paths[-1].read_text())
    assert man["format"] == "lfsim-mask-png" and man["version"] == 1
    assert (man["encoding"], man["container_bits"], man["level_bits"], man["max_level"]) == \
        ("linear-transmittance", bits, bits, top)
    assert man["calibration"] is None and man["rank"] == 2 and man["frame_rate_hz"] == 120.0
    assert man["frames"] == [{"subframe": 0, "front": "front_t0.png", "rear": "rear_t0.png"},
                             {"subframe": 1, "front": "front_t1.png", "rear": "rear_t1.png"}]
    assert [f["path"] for f in man["files"]] == names[:-1]
    assert lfsim.Display.from_dict(man["display"]) == small_display


def test_png_export_with_calibration(tmp_path, rng, small_display):
    m = _masks(rng, small_display, T=1)
    cal = DriveCalibration.gamma(2.2, bit_depth=8, black_level=0.001)
    paths = lfsim.export_masks_png(m, tmp_path, bits=8, calibration=cal)
    _, pix = _read_png(paths[0])
    # independent inverse: the level whose response is nearest (brute force over all 256)
    t = np.clip(m.front[0].astype(np.float64), 0, 1)
    ref = np.argmin(np.abs(cal.response[None, :] - t.reshape(-1, 1)), axis=1).reshape(t.shape)
    resp = cal.response
    assert np.all(np.abs(resp[pix] - t) <= np.abs(resp[ref] - t) + 1e-12)     # as near as the best
    assert np.mean(pix == ref) > 0.999                                       # ties aside, identical
    man = json.loads(paths[-1].read_text())
    assert (man["encoding"], man["calibration"], man["level_bits"]) == ("drive-level", "gamma 2.2", 8)

    cal10 = DriveCalibration.gamma(2.2, bit_depth=10)
    with pytest.raises(ValueError, match="10-bit drive levels, which do not fit a 8-bit PNG"):
        lfsim.export_masks_png(m, tmp_path / "x", bits=8, calibration=cal10)
    paths = lfsim.export_masks_png(m, tmp_path / "ten", bits=16, calibration=cal10)
    _, pix = _read_png(paths[1])
    assert pix.dtype == np.uint16 and pix.max() <= 1023 and pix.max() > 900
    man = json.loads(paths[-1].read_text())
    assert (man["container_bits"], man["level_bits"], man["max_level"]) == (16, 10, 1023)
    with pytest.raises(ValueError, match="bits must be 8 or 16"):
        lfsim.export_masks_png(m, tmp_path / "y", bits=12)


# --------------------------------------------------------------------------- property: any float32


@settings(max_examples=15, deadline=None)
@given(data=st.data())
def test_roundtrip_any_values(tmp_path_factory, data):
    """Every finite non-negative float32 (views) and every float32 in [0, 1] (masks) survives."""
    h, w = data.draw(st.integers(2, 7)), data.draw(st.integers(2, 9))
    n, T = data.draw(st.integers(1, 3)), data.draw(st.integers(1, 3))
    d = lfsim.Display.prototype().crop(w, h, offset=(data.draw(st.integers(0, 100)), 3))
    views = data.draw(arrays(np.float32, (n, h, w, 3), elements=st.floats(0, float(np.finfo(np.float32).max), width=32)))
    masks = data.draw(arrays(np.float32, (2, T, h, w, 3), elements=st.floats(0, 1, width=32)))
    eyes = data.draw(arrays(np.float64, (n, 3), elements=st.floats(0.01, 10.0)))
    tmp = tmp_path_factory.mktemp("prop")
    v2, e2, d2 = lfsim.load_views(lfsim.save_views(tmp / "v.exr", views, eyes, d))
    assert np.array_equal(v2.view(np.uint32), views.view(np.uint32)) and np.array_equal(e2, eyes) and d2 == d
    m = Masks(masks[0], masks[1], d, eyes, beta=data.draw(st.floats(1e-6, 10.0)))
    m2 = lfsim.load_masks(lfsim.save_masks(tmp / "m.exr", m))
    assert np.array_equal(m2.front.view(np.uint32), m.front.view(np.uint32))
    assert np.array_equal(m2.rear.view(np.uint32), m.rear.view(np.uint32)) and m2.beta == m.beta
