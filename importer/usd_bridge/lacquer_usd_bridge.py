# Lacquer's USD bridge: reads USD stages with Pixar's usd-core and sends them to the Rust
# importer (lacquer-importer, importer/src/usd/). Embedded in the binary, written to a
# private temporary folder (mode 0700, also the working directory; removed once the hello
# is sent) and run isolated, as `python -I lacquer_usd_bridge.py --fds 3 4 --max-frame N`:
# nothing from the caller's working directory, the script's folder or the user's
# site-packages is importable, and PYTHONPATH's entries are put back below, after the
# standard library. One process serves a whole batch of assets.
#
# Protocol (version PROTOCOL below) on its own pipes: requests on fd 3, responses on fd 4
# (`--stdio` where descriptors cannot be passed: then stdin / stdout, moved off fd 1 first);
# fd 1 is the caller's stderr pipe, so nothing printed (TF_DEBUG, a plugin) can corrupt it.
# Every frame is the magic word b"LQUB", a little-endian u32 byte length (at most
# --max-frame), then the bytes:
#   bridge -> hello frame: JSON {"bridge": "lacquer-usd", "protocol": N, "usd": "0.26.11",
#             "schema": whether usd-core registered the layered model's schema}
#             or {"bridge": "lacquer-usd", "protocol": N, "error": "no-pxr", "message": ...}
#   client -> request frame: JSON {"op": "import", "path": ..., "variants": [[set, name]...],
#             "geometry": bool, "roots": [resolved folder...] or null (anywhere)} or
#             {"op": "validate", "path": ..., "variants": ..., "roots": ..., "explore_variants": N or
#             absent} (UsdValidation's registered validators and Lacquer's own USD checks over the
#             composed stage; with explore_variants, over up to N other variant selections too) or
#             {"op": "validators"} (the registry's validators: name, doc, keywords, no stage) or
#             {"op": "quit"}; with LACQUER_BRIDGE_TEST_OPS=1 in the environment only, the
#             test-only ops "sleep", "crash", "access" (the file-access rule's verdicts
#             on "paths" under "roots") and "modules" (whether MaterialX is imported) (and every import first sleeps
#             LACQUER_BRIDGE_TEST_IMPORT_SLEEP seconds)
#   bridge -> response frame: u32 header length, header JSON, then one blob of
#             little-endian arrays; the header's "arrays" name each as
#             {"dtype": "f32"|"f64"|"i32"|"u8", "offset": bytes, "count": elements}.
# Heavy arrays cross as the Vt arrays' own buffers (memoryview), never as JSON.

# The standard library first, before PYTHONPATH joins sys.path.
import json
import os
import re
import stat
import struct
import sys
import time

PROTOCOL = 2
MAGIC = b"LQUB"
TEST_OPS = os.environ.get("LACQUER_BRIDGE_TEST_OPS") == "1"


def _arguments(argv):
    fds, max_frame = None, (2 << 30)
    i = 1
    while i < len(argv):
        if argv[i] == "--fds":
            fds = (int(argv[i + 1]), int(argv[i + 2]))
            i += 3
        elif argv[i] == "--max-frame":
            max_frame = int(argv[i + 1])
            i += 2
        else:  # --stdio
            i += 1
    return fds, max_frame


_fds, MAX_FRAME = _arguments(sys.argv)
if _fds is not None:
    _in = os.fdopen(_fds[0], "rb", buffering=0)
    _out_fd = _fds[1]
else:
    # The protocol on stdin / stdout: the response side moves to a private descriptor and
    # fd 1 becomes stderr, so that later prints cannot reach the protocol either.
    _in = sys.stdin.buffer
    _out_fd = os.dup(1)
    os.dup2(2, 1)
try:
    # Linux: a 1 MiB pipe (F_SETPIPE_SZ) instead of 64 KiB; the mesh arrays are megabytes.
    import fcntl
    fcntl.fcntl(_out_fd, 1031, 1 << 20)
except Exception:
    pass


def _pythonpath():
    """-I leaves PYTHONPATH out of sys.path, and a studio's USD install may need it: its
    (absolute) entries go after the standard library, so that no file on it can stand in for
    json or os, and before site-packages, so that its pxr wins as it would without -I."""
    entries = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and os.path.isabs(p)]
    sites = [i for i, p in enumerate(sys.path)
             if os.path.basename(p.rstrip("/\\")) in ("site-packages", "dist-packages")]
    at = sites[0] if sites else len(sys.path)
    sys.path[at:at] = [p for p in entries if p not in sys.path]


_pythonpath()


def write_all(data):
    """Writes a buffer straight to the pipe, without copying it into Python's buffer."""
    mv = memoryview(data).cast("B")
    while len(mv):
        n = os.write(_out_fd, mv)
        mv = mv[n:]


def send(payload):
    write_all(MAGIC + struct.pack("<I", len(payload)) + payload)


def read_exactly(n):
    parts, left = [], n
    while left:
        chunk = _in.read(left)
        if not chunk:
            return None
        parts.append(chunk)
        left -= len(chunk)
    return b"".join(parts)


def recv():
    head = read_exactly(8)
    if head is None or head[:4] != MAGIC:
        return None
    (n,) = struct.unpack("<I", head[4:])
    if n > MAX_FRAME:
        return None
    data = read_exactly(n)
    if data is None:
        return None
    return json.loads(data.decode("utf-8"))


try:
    from pxr import Usd, UsdGeom, UsdShade, UsdLux, Sdf, Gf, Vt, Tf, Ar
except Exception as e:  # no usd-core in this Python
    send(json.dumps({"bridge": "lacquer-usd", "protocol": PROTOCOL, "error": "no-pxr",
                     "message": "%s: %s" % (type(e).__name__, e)}).encode())
    sys.exit(0)


class Blob:
    """The response's binary part: arrays appended one after another, 8-byte aligned."""

    def __init__(self):
        self.parts = []
        self.size = 0
        self.arrays = []

    def add(self, data, dtype, count):
        pad = (-self.size) % 8
        if pad:
            self.parts.append(b"\0" * pad)
            self.size += pad
        mv = memoryview(data).cast("B")
        self.arrays.append({"dtype": dtype, "offset": self.size, "count": count})
        self.parts.append(mv)
        self.size += mv.nbytes
        return len(self.arrays) - 1


FORMATS = {"f": ("f32", 4), "d": ("f64", 8), "i": ("i32", 4), "e": ("f16", 2)}


def vt_array(blob, arr, comps):
    """A Vt array (VtVec3fArray, VtIntArray, ...) into the blob; None when empty."""
    if arr is None or len(arr) == 0:
        return None
    mv = memoryview(arr)
    fmt = mv.format
    if fmt not in FORMATS:
        raise ValueError("array format %r not supported" % fmt)
    dtype, size = FORMATS[fmt]
    if dtype == "f16" or dtype == "f64":
        # Half and double arrays become f32 through Vt's own conversion.
        conv = {2: Vt.Vec2fArray, 3: Vt.Vec3fArray, 1: Vt.FloatArray}[comps]
        arr = conv(arr) if comps != 1 else Vt.FloatArray([float(x) for x in arr])
        mv = memoryview(arr)
        dtype = "f32"
    return blob.add(mv, dtype, len(arr) * comps)


# Asset paths inside packages (.usdz): the bridge sends their bytes, read through Ar.
PACKAGE_ASSETS = {}


def jsonable(v):
    if v is None:
        return None
    if isinstance(v, (bool, int, float, str)):
        if isinstance(v, float) and (v != v or v in (float("inf"), float("-inf"))):
            return str(v)
        return v
    if isinstance(v, Sdf.AssetPath):
        if "[" in v.resolvedPath:
            PACKAGE_ASSETS.setdefault(v.resolvedPath, None)
        return {"asset": v.path, "resolved": v.resolvedPath}
    if hasattr(v, "__len__") and not isinstance(v, (bytes, dict)):
        try:
            return [jsonable(x) for x in v]
        except TypeError:
            pass
    return str(v)


def describe_shader(shader, depth, seen, diags):
    """A shader and, recursively, what its inputs connect to."""
    prim = shader.GetPrim()
    path = str(prim.GetPath())
    sid = shader.GetShaderId() or ""
    out = {"path": path, "id": str(sid), "inputs": {}}
    origin = prim.GetCustomDataByKey("lacquer_mtlx")
    if origin:  # translated from a MaterialX document: which one, which node
        out["mtlx"] = str(origin)
    if depth > 12 or path in seen:
        diags.append(["warning", "shader-network-cycle", path, "shader network too deep or cyclic; cut here"])
        return out
    seen = seen | {path}
    for inp in shader.GetInputs():
        name = inp.GetBaseName()
        entry = {}
        val = inp.Get()
        if val is not None:
            entry["value"] = jsonable(val)
        attr = inp.GetAttr()
        if attr.HasColorSpace():  # colorSpace metadata: the space of this value or texture file
            entry["colorspace"] = str(attr.GetColorSpace())
        if inp.HasConnectedSource():
            # Through node graphs and interface inputs to what produces the value.
            for attr in inp.GetValueProducingAttributes(False):
                src_prim = attr.GetPrim()
                if UsdShade.Output.IsOutput(attr) and src_prim.IsA(UsdShade.Shader):
                    entry["connect"] = {
                        "output": UsdShade.Output(attr).GetBaseName(),
                        "shader": describe_shader(UsdShade.Shader(src_prim), depth + 1, seen, diags),
                    }
                else:
                    v = attr.Get()
                    if v is not None:
                        entry["value"] = jsonable(v)
                break
        out["inputs"][name] = entry
    return out


def layered_inputs(prim):
    """The Lacquer layered schema: the LacquerLayerAPI instances in apiSchemas order."""
    layers = []
    for s in prim.GetAppliedSchemas():
        if s.startswith("LacquerLayerAPI:"):
            layers.append(s.split(":", 1)[1])
    if not layers:
        # The schema plugin may be missing in whoever wrote it: read the authored list op.
        op = prim.GetMetadata("apiSchemas")
        if op is not None:
            for s in op.GetAddedOrExplicitItems():
                if s.startswith("LacquerLayerAPI:"):
                    layers.append(s.split(":", 1)[1])
    return layers


def describe_material(mat, diags):
    mpath = str(mat.GetPath())
    shader = None
    context = None
    # ComputeSurfaceSource(ctx) falls back to the universal output: ask each context's own
    # output first (usd-core has no MaterialX plugin; the mtlx shaders are plain prims).
    for ctx in ("lacquer", "mtlx", ""):
        output = mat.GetSurfaceOutput(ctx)
        if not output or not output.HasConnectedSource():
            continue
        src = mat.ComputeSurfaceSource(ctx)
        if src and src[0]:
            shader = src[0]
            context = ctx or "universal"
            break
    prim = mat.GetPrim()
    display = prim.GetDisplayName() if hasattr(prim, "GetDisplayName") else ""
    out = {"path": mpath, "name": display or prim.GetName(), "context": context, "shader": None}
    if shader is None:
        diags.append(["warning", "material-no-surface", mpath,
                      "material has no surface shader in the lacquer, mtlx or universal render context"])
        return out
    desc = describe_shader(shader, 0, frozenset(), diags)
    if desc["id"] == "lacquer_layered":
        desc["layers"] = layered_inputs(shader.GetPrim())
    out["shader"] = desc
    return out


def mat_rows(m):
    return [m[i][j] for i in range(4) for j in range(4)]


def select_variants(stage, selections, diags):
    """Sets each (set, name) on every prim that has the variant set, in the session layer;
    repeated, since a selection can bring in prims with further variant sets."""
    if not selections:
        return
    stage.SetEditTarget(stage.GetSessionLayer())
    found = {s: False for s, _ in selections}
    selected = {s: False for s, _ in selections}
    lacking = {}
    for _ in range(8):
        changed = False
        for prim in stage.Traverse(Usd.TraverseInstanceProxies(Usd.PrimAllPrimsPredicate)):
            vsets = prim.GetVariantSets()
            names = vsets.GetNames()
            for s, v in selections:
                if s in names:
                    found[s] = True
                    vs = vsets.GetVariantSet(s)
                    if v not in vs.GetVariantNames():
                        lacking.setdefault((s, v), (str(prim.GetPath()), list(vs.GetVariantNames())))
                        continue
                    selected[s] = True
                    if vs.GetVariantSelection() != v:
                        vs.SetVariantSelection(v)
                        changed = True
        if not changed:
            break
    for s, v in selections:
        if not found[s]:
            raise BridgeError("variant", "no prim has a variant set named %r" % s)
        where = lacking.get((s, v))
        if where and not selected[s]:
            raise BridgeError("variant", "%s has variant set %r but no variant %r (it has: %s)"
                              % (where[0], s, v, ", ".join(where[1])))
        if where:
            diags.append(["warning", "variant-missing", where[0],
                          "variant set %r here has no variant %r; its own selection is kept" % (s, v)])


def tf_message(e):
    """USD's own words from a Tf.ErrorException, without the C++ function and file."""
    text = str(e).strip()
    out = []
    for line in text.splitlines():
        line = line.strip()
        m = re.match(r"Error in '[^']*' at line \d+ in file [^:]* : '(.*)'?$", line)
        if m:
            line = m.group(1).rstrip("'")
        if line:
            out.append(line)
    return "; ".join(out) or text


class BridgeError(Exception):
    def __init__(self, kind, message):
        Exception.__init__(self, message)
        self.kind = kind


def primvar_info(blob, pv, comps):
    if not pv or not pv.HasValue():
        return None
    vals = pv.Get()
    if vals is None or len(vals) == 0:
        return None
    info = {"interpolation": str(pv.GetInterpolation()), "values": vt_array(blob, vals, comps), "count": len(vals)}
    if pv.IsIndexed():
        idx = pv.GetIndices()
        if idx is not None and len(idx):
            info["indices"] = vt_array(blob, idx, 1)
    return info


def _special_kind(mode):
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a file"


def _inside(real, root):
    return real == root or real.startswith(root if root.endswith(os.sep) else root + os.sep)


def access_refusal(path, roots):
    """The file-access rule of lacquer_importer::access (importer/src/access.rs), in its
    words: None when `path` may be opened, else why not. The path is resolved (links
    followed), must be a regular file and lie inside one of `roots` (resolved folders; None:
    anywhere). A path that does not resolve is None here: usd-core reports it."""
    real = os.path.realpath(path)
    try:
        mode = os.stat(real).st_mode
    except OSError:
        return None
    kind = _special_kind(mode)
    if kind is not None:
        return "it resolves to %s, which is %s, not a regular file (refused)" % (real, kind)
    if roots is not None and not any(_inside(real, r) for r in roots):
        return ("it resolves to %s, outside the asset's folder and every allowed root (refused; "
                "--allow-root DIR allows a folder, --allow-outside-textures everything)" % real)
    return None


def _refused(what, uri, problem):
    return BridgeError("refused", json.dumps({"what": what, "uri": uri, "problem": problem}))


# MaterialX documents (.mtlx). usd-core from PyPI has no MaterialX file-format plugin, so a
# reference, payload or sublayer naming a .mtlx is a composition error there. The bridge
# reads such a document with MaterialX's own Python package (PyPI `materialx`, imported
# only when a .mtlx is met: the start of the bridge does not pay for it) and translates it
# into an anonymous Sdf layer laid out as usdMtlx lays it out (/MaterialX/Materials/<name>,
# a Material whose `outputs:mtlx:surface` connects to a Shader with the node definition's
# name as info:id, the node graphs that feed it as Shaders below it); the arc is pointed at
# that layer, and the stage composes as usdview's would.
MATERIALX_INSTALL = ".venv/bin/pip install materialx==1.39.5 (or scripts/setup)"
_MX = None


def materialx():
    """MaterialX and its standard library of node definitions, loaded once."""
    global _MX
    if _MX is None:
        try:
            import MaterialX as mx
        except Exception as e:
            raise BridgeError("no-materialx", "reading a MaterialX document needs the MaterialX Python package, which %s "
                              "cannot import (%s: %s); install it with: %s"
                              % (sys.executable, type(e).__name__, e, MATERIALX_INSTALL))
        lib = mx.createDocument()
        mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
        _MX = (mx, lib)
    return _MX


def is_mtlx(path):
    return path.lower().split("[", 1)[0].endswith(".mtlx")


# Nodes the importer maps (texture reads and what it follows through to one), by category.
MTLX_MAPPED = {"image", "tiledimage", "texcoord", "geompropvalue", "normalmap", "extract", "convert", "dot",
               "multiply"}
# Surface shaders the importer maps.
MTLX_SURFACES = {"standard_surface", "open_pbr_surface", "UsdPreviewSurface", "gltf_pbr"}
# Arithmetic folded here when every input is a constant: what real exports put between a
# value and the shader (the model has constants and texture * factor, no node graphs).
MTLX_FOLDED = {
    "constant": lambda i: i["value"],
    "multiply": lambda i: _zip(i["in1"], i["in2"], lambda a, b: a * b),
    "add": lambda i: _zip(i["in1"], i["in2"], lambda a, b: a + b),
    "subtract": lambda i: _zip(i["in1"], i["in2"], lambda a, b: a - b),
    "divide": lambda i: _zip(i["in1"], i["in2"], lambda a, b: a / b if b else 0.0),
    "max": lambda i: _zip(i["in1"], i["in2"], max),
    "min": lambda i: _zip(i["in1"], i["in2"], min),
    "power": lambda i: _zip(i["in1"], i["in2"], lambda a, b: abs(a) ** b),
    "mix": lambda i: _zip(_zip(i["bg"], i["mix"], lambda a, m: a * (1 - m)),
                          _zip(i["fg"], i["mix"], lambda a, m: a * m), lambda a, b: a + b),
    "clamp": lambda i: _zip(_zip(i["in"], i["low"], max), i["high"], min),
    "invert": lambda i: _zip(i["amount"], i["in"], lambda a, b: a - b),
    "oneminus": lambda i: _zip(1.0, i["in"], lambda a, b: a - b),
}

SDF_TYPES = None


def _sdf_type(mx_type):
    global SDF_TYPES
    if SDF_TYPES is None:
        t = Sdf.ValueTypeNames
        SDF_TYPES = {"float": t.Float, "integer": t.Int, "boolean": t.Bool, "color3": t.Color3f, "color4": t.Color4f,
                     "vector2": t.Float2, "vector3": t.Float3, "vector4": t.Float4, "string": t.String,
                     "filename": t.Asset, "surfaceshader": t.Token, "material": t.Token}
    return SDF_TYPES.get(mx_type, Sdf.ValueTypeNames.Token)


def _plain(v):
    """A MaterialX value as a float, int, bool, str or tuple of floats."""
    if hasattr(v, "asTuple"):
        return tuple(float(x) for x in v.asTuple())
    return v


def _zip(a, b, f):
    if isinstance(a, tuple) or isinstance(b, tuple):
        n = len(a) if isinstance(a, tuple) else len(b)
        a = a if isinstance(a, tuple) else (a,) * n
        b = b if isinstance(b, tuple) else (b,) * n
        return tuple(float(f(float(x), float(y))) for x, y in zip(a, b))
    return float(f(float(a), float(b)))


def _sdf_value(v, sdf_type):
    v = _plain(v)
    if isinstance(v, tuple):
        return {2: Gf.Vec2f, 3: Gf.Vec3f, 4: Gf.Vec4f}.get(len(v), lambda *x: None)(*v)
    if sdf_type in (Sdf.ValueTypeNames.Color3f, Sdf.ValueTypeNames.Float3) and isinstance(v, (int, float)):
        return Gf.Vec3f(float(v))
    return v


# Nested XIncludes followed at most this deep (a document including itself is caught
# before: it is a cycle).
MTLX_MAX_INCLUDE_DEPTH = 16


def package_parts(path):
    """(package, inner path) of a file inside a package (`/a/p.usdz[in/x.mtlx]`), else
    (None, path)."""
    if path.endswith("]") and "[" in path:
        i = path.index("[")
        return path[:i], path[i + 1:-1]
    return None, path


def sibling(doc, rel):
    """`rel` against the folder of the document at `doc`, inside its package if it is in one."""
    package, inner = package_parts(doc)
    joined = os.path.normpath(os.path.join(os.path.dirname(inner), rel))
    return joined if package is None else "%s[%s]" % (package, joined.replace(os.sep, "/"))


def asset_exists(path):
    if package_parts(path)[0] is None:
        return os.path.isfile(path)
    from pxr import Ar
    return bool(str(Ar.GetResolver().Resolve(path)))


def read_text(path, limit=64 << 20):
    """A document's text, on disk or inside a package (read through Ar): at most `limit`
    bytes, UTF-8."""
    if package_parts(path)[0] is None:
        with open(path, "rb") as f:
            data = f.read(limit)
    else:
        from pxr import Ar
        asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(path))
        if not asset:
            raise OSError("not in its package")
        data = bytes(asset.GetBuffer())[:limit]
    return data.decode("utf-8")


class MtlxTranslation:
    """One .mtlx document into one anonymous layer; `diags` gets what cannot be mapped."""

    def __init__(self, path, diags, roots=None):
        self.path = path
        self.name = os.path.basename(path)
        self.diags = diags
        self.roots = roots
        self.layer = Sdf.Layer.CreateAnonymous(self.name + ".usda")

    def include_reader(self, mx):
        """MaterialX's XInclude hook: each included document resolved against the folder of
        the one that includes it and read under the file-access rule (a refusal ends the
        import, as for any file the asset names), cycles and depth over
        MTLX_MAX_INCLUDE_DEPTH refused with the chain named."""
        real_path = lambda p: p if package_parts(p)[0] is not None else os.path.realpath(p)
        chain = [real_path(self.path)]

        def read(doc, filename, search_path, options):
            href = filename.asString()
            including = chain[-1]
            found = sibling(including, href)
            names = " -> ".join(os.path.basename(package_parts(c)[1]) for c in chain)
            if not asset_exists(found):
                raise ValueError("XInclude \"%s\" in %s does not resolve (looked for %s)" % (href, including, found))
            # Inside a package, the package file is what the rule checks.
            problem = access_refusal(package_parts(found)[0] or found, self.roots)
            if problem is not None:
                raise _refused("MaterialX XInclude (in %s)" % including, href, problem)
            real = real_path(found)
            if real in chain:
                raise ValueError("XInclude cycle: %s -> %s" % (names, os.path.basename(real)))
            if len(chain) > MTLX_MAX_INCLUDE_DEPTH:
                raise ValueError("XIncludes nested deeper than %d: %s" % (MTLX_MAX_INCLUDE_DEPTH, names))
            chain.append(real)
            try:
                mx.readFromXmlString(doc, read_text(real), mx.FileSearchPath(), options)
            finally:
                chain.pop()
        return read

    def warn(self, code, message):
        self.diags.append(["warning", code, self.path, "%s: %s" % (self.name, message)])

    def run(self, text):
        mx, lib = materialx()
        doc = mx.createDocument()
        opts = mx.XmlReadOptions()
        # Every file read goes through the access check: XIncludes through include_reader.
        opts.readXIncludeFunction = self.include_reader(mx)
        try:
            mx.readFromXmlString(doc, text, mx.FileSearchPath(), opts)
        except BridgeError:
            raise
        except Exception as e:
            self.diags.append(["error", "mtlx-unreadable", self.path,
                               "MaterialX document %s does not parse (%s); it defines no materials, and a prim bound "
                               "to one of them gets the default material" % (self.path, str(e).strip() or type(e).__name__)])
            return self.layer
        # The document's own materials, found before the data library (800 definitions) is attached.
        materials = doc.getMaterialNodes()
        doc.setDataLibrary(lib)
        self.mx, self.doc = mx, doc
        self.space = doc.getColorSpace() or "lin_rec709"
        # One change notification for the whole layer, not one per spec.
        with Sdf.ChangeBlock():
            for name in ("MaterialX", "MaterialX/Materials"):
                spec = Sdf.CreatePrimInLayer(self.layer, "/" + name)
                spec.specifier = Sdf.SpecifierDef
            self.layer.GetPrimAtPath("/MaterialX").typeName = "Scope"
            self.layer.defaultPrim = "MaterialX"
            for mat in materials:
                try:
                    self.material(mat)
                except Exception as e:  # a document MaterialX reads but this cannot translate
                    self.diags.append(["error", "mtlx-unreadable", self.path,
                                       "%s: material %r cannot be translated (%s: %s); its translation stops there"
                                       % (self.name, mat.getName(), type(e).__name__, str(e).strip())])
        return self.layer

    def material(self, mat):
        mpath = Sdf.Path("/MaterialX/Materials").AppendChild(Tf.MakeValidIdentifier(mat.getName()))
        spec = Sdf.CreatePrimInLayer(self.layer, mpath)
        spec.specifier = Sdf.SpecifierDef
        spec.typeName = "Material"
        shaders = [n for n in self.mx.getShaderNodes(mat) if n.getType() == "surfaceshader"]
        if not shaders:
            self.warn("mtlx-material-no-surface", "material %r has no surfaceshader node" % mat.getName())
            return
        self.made = {}
        shader = shaders[0]
        if shader.getCategory() not in MTLX_SURFACES:
            self.warn("mtlx-node-unsupported", "material %r: surface shader node %r is a %s, which Lacquer cannot map "
                      "(it maps %s); the default material is used"
                      % (mat.getName(), shader.getName(), shader.getCategory(), ", ".join(sorted(MTLX_SURFACES))))
        spath = self.node(shader, mpath)
        out = Sdf.AttributeSpec(spec, "outputs:mtlx:surface", Sdf.ValueTypeNames.Token)
        out.connectionPathList.explicitItems = [spath.AppendProperty("outputs:out")]

    def node(self, node, mpath):
        """The Shader prim of `node` (made once per material), its inputs written."""
        key = node.getNamePath()
        if key in self.made:
            return self.made[key]
        parent = mpath
        graph = node.getParent()
        if graph is not None and graph.isA(self.mx.NodeGraph):
            parent = mpath.AppendChild(Tf.MakeValidIdentifier(graph.getName()))
            if not self.layer.GetPrimAtPath(parent):
                g = Sdf.CreatePrimInLayer(self.layer, parent)
                g.specifier = Sdf.SpecifierDef
                g.typeName = "NodeGraph"
        path = parent.AppendChild(Tf.MakeValidIdentifier(node.getName()))
        self.made[key] = path
        spec = Sdf.CreatePrimInLayer(self.layer, path)
        spec.specifier = Sdf.SpecifierDef
        spec.typeName = "Shader"
        nd = node.getNodeDef()
        node_id = nd.getName() if nd is not None else "ND_%s_%s" % (node.getCategory(), node.getType())
        Sdf.AttributeSpec(spec, "info:id", Sdf.ValueTypeNames.Token, variability=Sdf.VariabilityUniform).default = node_id
        spec.customData = {"lacquer_mtlx": "%s node %s" % (self.path, key)}
        Sdf.AttributeSpec(spec, "outputs:out", _sdf_type(node.getType()))
        for inp in node.getInputs():
            self.input(node, inp, spec, mpath)
        return path

    def source(self, inp):
        """What an input connects to: (node, output name) or (None, value) or (None, None)."""
        graph_name = inp.getNodeGraphString()
        if graph_name:
            graph = self.doc.getNodeGraph(graph_name)
            out = None
            if graph is not None:
                out = graph.getOutput(inp.getOutputString()) if inp.getOutputString() else (graph.getOutputs() or [None])[0]
            if out is None:
                return None, None
            return self.output_source(out)
        iface = inp.getInterfaceName()
        if iface:
            graph = inp.getParent().getParent()
            gi = graph.getInput(iface) if graph is not None and hasattr(graph, "getInput") else None
            if gi is None:
                return None, None
            if gi.getNodeName() or gi.getNodeGraphString():
                return self.source(gi)
            return None, gi.getValue()
        if inp.getNodeName():
            n = inp.getConnectedNode()
            return n, inp.getOutputString() or "out"
        return None, inp.getValue()

    def output_source(self, out):
        if out.getNodeName():
            return out.getConnectedNode(), out.getOutputString() or "out"
        if out.getInterfaceName() or out.getNodeGraphString():
            return self.source(out)
        return None, out.getValue()

    def fold(self, node, depth=0):
        """The constant a node computes when every input is a constant, else None."""
        fn = MTLX_FOLDED.get(node.getCategory())
        nd = node.getNodeDef()
        if fn is None or nd is None or depth > 32:
            return None
        values = {}
        for ndi in nd.getActiveInputs():
            inp = node.getInput(ndi.getName())
            if inp is None:
                v = ndi.getValue()
            else:
                src, v = self.source(inp)
                if src is not None:
                    v = self.fold(src, depth + 1)
            if v is None:
                return None
            values[ndi.getName()] = _plain(v)
        try:
            return fn(values)
        except Exception:
            return None

    def input(self, node, inp, spec, mpath):
        name = inp.getName()
        ty = inp.getType()
        sdf_type = _sdf_type(ty)
        src, value = self.source(inp)
        attr = Sdf.AttributeSpec(spec, "inputs:" + name, sdf_type)
        if src is not None:
            folded = self.fold(src)
            if folded is not None:
                value = folded
            elif src.getCategory() in MTLX_MAPPED or src.getCategory() in MTLX_SURFACES:
                attr.connectionPathList.explicitItems = [self.node(src, mpath).AppendProperty("outputs:out")]
                return
            else:
                # The model has no node graphs: what it cannot map falls back to the input's default.
                nd = node.getNodeDef()
                ndi = nd.getActiveInput(name) if nd is not None else None
                default = _plain(ndi.getValue()) if ndi is not None else None
                self.warn("mtlx-node-unsupported",
                          "node %r (a %s) feeding input %r of node %r cannot be mapped (Lacquer maps %s and folds "
                          "constant %s); %s"
                          % (src.getNamePath(), src.getCategory(), name, node.getNamePath(),
                             ", ".join(sorted(MTLX_MAPPED)), ", ".join(sorted(MTLX_FOLDED)),
                             "the input's default %r is used" % (default,) if default is not None else
                             "the input is left at its default"))
                value = default
        if value is None:
            return
        if ty == "filename":
            attr.default = Sdf.AssetPath(self.filename(node, inp, str(value)))
            # The texture's colour space: the image's, for colour images only (MaterialX).
            if node.getType() in ("color3", "color4"):
                attr.SetInfo("colorSpace", inp.getActiveColorSpace() or self.space)
            return
        v = _sdf_value(value, sdf_type)
        if v is None:
            return
        attr.default = v
        if ty in ("color3", "color4"):
            cs = inp.getActiveColorSpace() or self.space
            if cs:
                attr.SetInfo("colorSpace", cs)

    def filename(self, node, inp, value):
        """The absolute path of a file input: fileprefix + value, against the document's folder
        (inside its package, if it is in one)."""
        prefix = inp.getActiveFilePrefix()
        full = sibling(self.path, prefix + value)
        if not asset_exists(full):
            plain = sibling(self.path, value)
            if prefix and asset_exists(plain):
                # usdMtlx ignored fileprefix, and exports for it repeat the prefix in the value.
                self.diags.append(["info", "mtlx-fileprefix-repeated", self.path,
                                   "%s: node %r input %r: %s does not exist with fileprefix %r, the value alone does; "
                                   "%s is used" % (self.name, node.getNamePath(), inp.getName(), full, prefix, plain)])
                return plain
            # A file that does not exist: the importer warns, naming this node, and uses its default.
        return full


def read_mtlx(path, diags, roots):
    """The anonymous layer translating the .mtlx at `path` (already access-checked; the
    documents it includes are checked against `roots` as they are read)."""
    try:
        text = read_text(path)
    except (OSError, UnicodeDecodeError) as e:
        diags.append(["error", "mtlx-unreadable", path, "MaterialX document %s cannot be read (%s); it defines no "
                      "materials" % (path, e)])
        return Sdf.Layer.CreateAnonymous(os.path.basename(path) + ".usda")
    return MtlxTranslation(path, diags, roots).run(text)


def _redirect_list(list_op, anchor_layer, make):
    """The items of a reference / payload list op naming a .mtlx, pointed at its translation."""
    changed = False
    for field in ("explicitItems", "prependedItems", "appendedItems", "addedItems"):
        items = list(getattr(list_op, field))
        new, edited = [], False
        for it in items:
            if it.assetPath and is_mtlx(it.assetPath):
                layer = make(anchor_layer, it.assetPath)
                if layer is not None:
                    it = type(it)(layer.identifier, it.primPath, it.layerOffset)
                    edited = True
            new.append(it)
        if edited:
            setattr(list_op, field, new)
            changed = True
    return changed


def redirect_mtlx_arcs(layer, make):
    """Points every arc of `layer` that names a .mtlx at its translation; True if any did."""
    paths = []
    layer.Traverse(Sdf.Path.absoluteRootPath, lambda p: paths.append(p) if p.IsPrimPath() or p.IsPrimVariantSelectionPath() else None)
    changed = False
    for p in paths:
        spec = layer.GetPrimAtPath(p)
        if spec is None:
            continue
        if spec.hasReferences and _redirect_list(spec.referenceList, layer, make):
            changed = True
        if spec.hasPayloads and _redirect_list(spec.payloadList, layer, make):
            changed = True
    subs = list(layer.subLayerPaths)
    if any(is_mtlx(s) for s in subs):
        new = []
        for s in subs:
            made = make(layer, s) if is_mtlx(s) else None
            new.append(made.identifier if made is not None else s)
        layer.subLayerPaths[:] = new
        changed = True
    return changed


# The layers of the last closure walked, held until the next: the request that follows on the
# same stage (`lacquer validate` imports it, then runs UsdValidation) parses none of them again.
_HELD_LAYERS = []


def check_layer_closure(root, roots):
    """Every layer the stage would compose (sublayers, references, payloads, in every variant),
    walked layer by layer before composition, each checked by access_refusal before it is
    opened: a stage cannot make usd-core read outside the allowed roots."""
    global _HELD_LAYERS
    # A held layer whose file changed since it was read is read again (Reload without force
    # compares the file's modification time), so holding never serves stale text.
    for kept in _HELD_LAYERS:
        try:
            kept.Reload()
        except Tf.ErrorException:
            pass
    resolver = Ar.GetResolver()
    seen = {root.identifier}
    todo = [root]
    # The layers held so far stay held until the walk has found them again (FindOrOpen then
    # parses none of them); only those this stage no longer names are let go at the end.
    held = [root]
    naming_mtlx = []  # the layers that name a .mtlx: their arcs are redirected (kept alive)
    while todo:
        layer = todo.pop()
        for dep in sorted(layer.GetCompositionAssetDependencies()):
            if not dep:
                continue  # an empty asset path (@@), or an internal reference (</prim>): no layer
            if is_mtlx(dep):
                if not any(l is layer for l in naming_mtlx):
                    naming_mtlx.append(layer)
                continue  # checked when translated (mtlx_maker)
            try:
                anchored = Sdf.ComputeAssetPathRelativeToLayer(layer, dep)
            except Tf.ErrorException:
                continue  # not anchorable: composition reports it
            resolved = str(resolver.Resolve(anchored))
            if not resolved or resolved in seen:
                continue  # does not resolve: a composition error reports it
            seen.add(resolved)
            # Inside a package: the package file is what is opened.
            on_disk = resolved.split("[", 1)[0] if "[" in resolved else resolved
            problem = access_refusal(on_disk, roots)
            if problem is not None:
                raise _refused("layer %s (named by %s)" % (anchored, layer.identifier), dep, problem)
            try:
                sub = Sdf.Layer.FindOrOpen(resolved)
            except Tf.ErrorException:
                sub = None
            if sub is not None:
                todo.append(sub)
                held.append(sub)
    _HELD_LAYERS = held
    return naming_mtlx


def mtlx_maker(roots, diags, made):
    """The function giving the translated layer of the .mtlx an arc names (None: it does not
    resolve, and the composition error says so), under the file-access rule of every layer."""
    resolver = Ar.GetResolver()

    def make(anchor_layer, asset):
        anchored = Sdf.ComputeAssetPathRelativeToLayer(anchor_layer, asset)
        resolved = str(resolver.Resolve(anchored))
        if not resolved:
            diags.append(["warning", "mtlx-missing", anchor_layer.identifier,
                          "MaterialX document @%s@ (named by %s) does not resolve; the prims it would define are missing"
                          % (asset, anchor_layer.identifier)])
            return None
        if resolved not in made:
            problem = access_refusal(resolved.split("[", 1)[0], roots)
            if problem is not None:
                raise _refused("MaterialX document %s (named by %s)" % (anchored, anchor_layer.identifier), asset, problem)
            made[resolved] = read_mtlx(resolved, diags, roots)
        return made[resolved]
    return make


def open_root_layer(path):
    """The asset's own layer, opened alone (nothing it names is read yet)."""
    try:
        root = Sdf.Layer.FindOrOpen(path)
    except Tf.ErrorException as e:
        raise BridgeError("stage", tf_message(e))
    if root is None:
        raise BridgeError("stage", "usd-core could not read it as a usda, usdc or usdz layer (Sdf.Layer.FindOrOpen gave nothing)")
    return root


def import_stage(req):
    PACKAGE_ASSETS.clear()
    path = req["path"]
    diags = []
    made = {}  # resolved .mtlx path -> its translated layer
    make = mtlx_maker(req.get("roots"), diags, made)
    edited = []
    if is_mtlx(path):
        # A MaterialX document alone: its translation is the stage, every material described.
        root = make(Sdf.Layer.CreateAnonymous("request.usda"), path)
    else:
        root = open_root_layer(path)
        edited = [l for l in check_layer_closure(root, req.get("roots")) if redirect_mtlx_arcs(l, make)]
    try:
        return describe_stage(req, root, diags, is_mtlx(path))
    finally:
        # The redirected arcs were edits in memory: the layers go back to what is on disk.
        for l in edited:
            l.Reload(True)


def open_stage(req, root, diags):
    """The stage composed from `root`, every payload loaded, the request's variants selected."""
    try:
        stage = Usd.Stage.Open(root, Usd.Stage.LoadAll)
    except Tf.ErrorException as e:
        raise BridgeError("stage", tf_message(e))
    if stage is None:
        raise BridgeError("stage", "USD could not open the stage")
    select_variants(stage, req.get("variants") or [], diags)
    return stage


def describe_stage(req, root, diags, all_materials):
    stage = open_stage(req, root, diags)

    # Composition errors: references and payloads that do not resolve are reported.
    for err in stage.GetCompositionErrors() if hasattr(stage, "GetCompositionErrors") else []:
        diags.append(["warning", "composition-error", str(err.rootSite.path) if hasattr(err, "rootSite") else "",
                      str(err).strip()])

    blob = Blob()
    geometry = bool(req.get("geometry", True))
    header = {
        "up_axis": str(UsdGeom.GetStageUpAxis(stage)),
        "meters_per_unit": UsdGeom.GetStageMetersPerUnit(stage),
        "default_prim": str(stage.GetDefaultPrim().GetPath()) if stage.GetDefaultPrim() else None,
        "materials": [],
        "meshes": [],
        "lights": [],
        "cameras": [],
        "diagnostics": diags,
    }
    materials = {}

    def material_index(mat):
        if not mat:
            return None
        p = str(mat.GetPath())
        if p not in materials:
            materials[p] = len(header["materials"])
            header["materials"].append(describe_material(mat, diags))
        return materials[p]

    time_code = Usd.TimeCode.Default()
    if stage.HasAuthoredTimeCodeRange():
        time_code = Usd.TimeCode(stage.GetStartTimeCode())
    xcache = UsdGeom.XformCache(time_code)
    meshes = {}  # mesh key -> index in header["meshes"]
    bbox_purposes = [UsdGeom.Tokens.default_, UsdGeom.Tokens.render]

    def unresolved_binding(prim):
        # A binding (here or on an ancestor) whose target is not a Material on the stage.
        p = prim
        while p and not p.IsPseudoRoot():
            rel = UsdShade.MaterialBindingAPI(p).GetDirectBindingRel()
            targets = rel.GetTargets() if rel else []
            if targets:
                diags.append(["warning", "material-binding-unresolved", str(prim.GetPath()),
                              "%s binds %s (via %s), which is not a Material on the stage; the default material is used"
                              % (prim.GetPath(), targets[0], p.GetPath())])
                return
            p = p.GetParent()

    def add_mesh(prim, key, world_rows_list):
        if key in meshes:
            header["meshes"][meshes[key]]["transforms"].extend(world_rows_list)
            return
        mesh = UsdGeom.Mesh(prim)
        mpath = str(prim.GetPath())
        entry = {"path": key, "name": prim.GetName(), "transforms": list(world_rows_list)}
        binding = UsdShade.MaterialBindingAPI(prim)
        mat, _rel = binding.ComputeBoundMaterial()
        if not mat:
            unresolved_binding(prim)
        entry["material"] = material_index(mat)
        subsets = []
        for sub in binding.GetMaterialBindSubsets():
            smat, _ = UsdShade.MaterialBindingAPI(sub.GetPrim()).ComputeBoundMaterial()
            if not smat:
                unresolved_binding(sub.GetPrim())
            ind = sub.GetIndicesAttr().Get(time_code)
            et = sub.GetElementTypeAttr().Get()
            if et and et != "face":
                diags.append(["warning", "subset-element-type", str(sub.GetPath()),
                              "GeomSubset elementType %s is not face; skipped" % et])
                continue
            subsets.append({"name": sub.GetPrim().GetName(), "material": material_index(smat),
                            "indices": vt_array(blob, ind, 1) if ind is not None and len(ind) else None})
        entry["subsets"] = subsets
        if geometry:
            scheme = mesh.GetSubdivisionSchemeAttr().Get()
            if scheme and scheme != "none":
                entry["subdivision"] = str(scheme)
            entry["orientation"] = str(mesh.GetOrientationAttr().Get() or "rightHanded")
            entry["double_sided"] = bool(mesh.GetDoubleSidedAttr().Get())
            pts = mesh.GetPointsAttr().Get(time_code)
            fvc = mesh.GetFaceVertexCountsAttr().Get(time_code)
            fvi = mesh.GetFaceVertexIndicesAttr().Get(time_code)
            entry["points"] = vt_array(blob, pts, 3)
            entry["point_count"] = len(pts) if pts is not None else 0
            entry["face_counts"] = vt_array(blob, fvc, 1)
            entry["face_indices"] = vt_array(blob, fvi, 1)
            api = UsdGeom.PrimvarsAPI(prim)
            # displayColor, when it is one colour: what a primvar reader in the material reads.
            dpv = api.GetPrimvar("displayColor")
            if dpv and dpv.HasValue():
                dc = dpv.ComputeFlattened(time_code)
                if dc is not None and len(dc) >= 1 and (len(dc) == 1 or dpv.GetInterpolation() == "constant"):
                    entry["display_color"] = [float(dc[0][0]), float(dc[0][1]), float(dc[0][2])]
            npv = api.GetPrimvar("normals")
            if npv and npv.HasAuthoredValue():
                entry["normals"] = primvar_info(blob, npv, 3)
            else:
                nattr = mesh.GetNormalsAttr()
                nv = nattr.Get(time_code)
                if nv is not None and len(nv):
                    entry["normals"] = {"interpolation": str(mesh.GetNormalsInterpolation()),
                                        "values": vt_array(blob, nv, 3), "count": len(nv)}
            # Texture coordinates: st first, then any other float2 primvars (uv1 for the second).
            uv_names = []
            for pv in api.GetPrimvarsWithValues():
                tn = pv.GetTypeName()
                if tn in (Sdf.ValueTypeNames.TexCoord2fArray, Sdf.ValueTypeNames.Float2Array,
                          Sdf.ValueTypeNames.TexCoord2dArray, Sdf.ValueTypeNames.Double2Array,
                          Sdf.ValueTypeNames.TexCoord2hArray, Sdf.ValueTypeNames.Half2Array):
                    uv_names.append(pv.GetPrimvarName())
            uv_names.sort(key=lambda n: (n != "st", n))
            entry["uvs"] = []
            for n in uv_names[:2]:
                info = primvar_info(blob, api.GetPrimvar(n), 2)
                if info:
                    info["name"] = str(n)
                    entry["uvs"].append(info)
            if len(uv_names) > 2:
                diags.append(["info", "primvar-ignored", mpath,
                              "only two texture coordinate primvars are read (%s); ignored: %s"
                              % (", ".join(uv_names[:2]), ", ".join(uv_names[2:]))])
        meshes[key] = len(header["meshes"])
        header["meshes"].append(entry)

    def light_entry(prim, world):
        # Numbers through jsonable: NaN and infinities cross as strings ("nan", "inf"),
        # which JSON cannot hold, for the importer to refuse by name.
        t = prim.GetTypeName()
        api = UsdLux.LightAPI(prim)
        num = lambda attr, fallback: jsonable(float(v)) if (v := attr.Get(time_code)) is not None else fallback
        color = api.GetColorAttr().Get(time_code)
        e = {"path": str(prim.GetPath()), "type": str(t), "transform": mat_rows(world),
             "intensity": num(api.GetIntensityAttr(), 1.0),
             "exposure": num(api.GetExposureAttr(), 0.0),
             "color": jsonable([float(c) for c in color]) if color is not None else [1, 1, 1],
             "normalize": bool(api.GetNormalizeAttr().Get(time_code) or False)}
        if api.GetEnableColorTemperatureAttr().Get(time_code):
            e["color_temperature"] = num(api.GetColorTemperatureAttr(), 6500.0)
        if prim.HasAPI(UsdLux.ShapingAPI):
            sh = UsdLux.ShapingAPI(prim)
            angle = sh.GetShapingConeAngleAttr().Get(time_code)
            if angle is not None and angle < 180:
                e["cone_angle"] = float(angle)
                e["cone_softness"] = float(sh.GetShapingConeSoftnessAttr().Get(time_code) or 0.0)
        if t == "SphereLight":
            e["radius"] = num(UsdLux.SphereLight(prim).GetRadiusAttr(), 0.5)
        elif t == "RectLight":
            r = UsdLux.RectLight(prim)
            e["width"] = num(r.GetWidthAttr(), 1.0)
            e["height"] = num(r.GetHeightAttr(), 1.0)
        elif t == "DiskLight":
            e["radius"] = num(UsdLux.DiskLight(prim).GetRadiusAttr(), 0.5)
        elif t == "DistantLight":
            e["angle"] = num(UsdLux.DistantLight(prim).GetAngleAttr(), 0.53)
        elif t == "DomeLight":
            dome = UsdLux.DomeLight(prim)
            f = dome.GetTextureFileAttr().Get(time_code)
            e["texture"] = jsonable(f) if f is not None else None
            e["texture_format"] = str(dome.GetTextureFormatAttr().Get(time_code) or "automatic")
        return e

    pred = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    def point_instancer(prim):
        pi = UsdGeom.PointInstancer(prim)
        protos = pi.GetPrototypesRel().GetTargets()
        ind = pi.GetProtoIndicesAttr().Get(time_code)
        if not protos or ind is None:
            return
        xfs = pi.ComputeInstanceTransformsAtTime(time_code, time_code)
        inst_world = xcache.GetLocalToWorldTransform(prim)
        by_proto = {}
        for k, pidx in enumerate(ind):
            if 0 <= pidx < len(protos) and k < len(xfs):
                by_proto.setdefault(pidx, []).append(xfs[k] * inst_world)
            else:
                diags.append(["warning", "instancer-bad-index", str(prim.GetPath()),
                              "instance %d has prototype index %d of %d" % (k, pidx, len(protos))])
                break
        for pidx, worlds in by_proto.items():
            proto = stage.GetPrimAtPath(protos[pidx])
            if not proto:
                diags.append(["warning", "instancer-prototype-missing", str(prim.GetPath()),
                              "prototype %s does not exist" % protos[pidx]])
                continue
            parent = proto.GetParent()
            for sub in Usd.PrimRange(proto, pred):
                if sub.IsA(UsdGeom.Mesh):
                    rel = xcache.ComputeRelativeTransform(sub, parent)[0]
                    key = str(sub.GetPrimInPrototype().GetPath()) if sub.IsInstanceProxy() else str(sub.GetPath())
                    add_mesh(sub, key, [mat_rows(rel * w) for w in worlds])

    it = iter(Usd.PrimRange(stage.GetPseudoRoot(), pred))
    for prim in it:
        img = UsdGeom.Imageable(prim)
        if img:
            vis = img.GetVisibilityAttr().Get(time_code)
            purpose = img.GetPurposeAttr().Get()
            if vis == UsdGeom.Tokens.invisible or purpose in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
                it.PruneChildren()
                continue
        if prim.IsA(UsdGeom.PointInstancer):
            it.PruneChildren()
            if geometry:
                point_instancer(prim)
            continue
        if prim.IsA(UsdGeom.Mesh):
            world = xcache.GetLocalToWorldTransform(prim)
            key = str(prim.GetPrimInPrototype().GetPath()) if prim.IsInstanceProxy() else str(prim.GetPath())
            add_mesh(prim, key, [mat_rows(world)])
        elif prim.IsA(UsdGeom.Gprim) and geometry:
            diags.append(["info", "gprim-unsupported", str(prim.GetPath()),
                          "%s is not a Mesh; only UsdGeom.Mesh is drawn" % prim.GetTypeName()])
        elif prim.IsA(UsdGeom.Camera):
            cam = UsdGeom.Camera(prim).GetCamera(time_code)
            header["cameras"].append({"path": str(prim.GetPath()),
                                      "transform": mat_rows(xcache.GetLocalToWorldTransform(prim)),
                                      "vertical_aperture": cam.verticalAperture, "focal_length": cam.focalLength,
                                      "near": cam.clippingRange.min, "far": cam.clippingRange.max,
                                      "projection": str(cam.projection)})
        elif prim.HasAPI(UsdLux.LightAPI):
            header["lights"].append(light_entry(prim, xcache.GetLocalToWorldTransform(prim)))

    if all_materials:
        for prim in stage.Traverse():
            if prim.IsA(UsdShade.Material):
                material_index(UsdShade.Material(prim))
    elif not header["meshes"]:
        diags.append(["info", "stage-no-meshes", header["default_prim"] or "/",
                      "the composed stage defines no UsdGeom.Mesh (prims under an `over` are not defined: "
                      "a layer meant to be referenced or sublayered draws nothing alone)"])
    packaged = {}
    from pxr import Ar
    resolver = Ar.GetResolver()
    for resolved in list(PACKAGE_ASSETS):
        try:
            asset = resolver.OpenAsset(Ar.ResolvedPath(resolved))
            data = asset.GetBuffer() if asset else None
        except Exception as e:
            data = None
        if data is None:
            diags.append(["warning", "package-asset-unreadable", resolved, "cannot read %s from its package" % resolved])
            continue
        packaged[resolved] = blob.add(memoryview(data), "u8", len(data))
    header["package_files"] = packaged
    header["arrays"] = blob.arrays
    return header, blob


# Every validator usd-core registers, loaded once per bridge process (a batch).
_VALIDATORS = None
_LAST_STAGE = None

ERROR_TYPES = {"Error": "error", "Warn": "warning", "Info": "info", "None_": "hint"}


def _strongest_spec(prim):
    """(layer, path in that layer) of a prim's strongest spec: where its opinion is authored
    (the path differs from the prim's under a reference or inside a variant)."""
    try:
        stack = prim.GetPrimStack()
    except Exception:
        stack = None
    # The session layer (anonymous) holds the pseudo-root's strongest spec: skip it.
    spec = next((spec for spec in stack or [] if not spec.layer.anonymous), None)
    if spec is None:
        return None, None
    return spec.layer.identifier, str(spec.path)


def _site(site):
    """[path, layer, spec path] of a UsdValidation error site: a prim or property (and the
    layer and path of its prim's strongest spec), or a layer alone."""
    path, layer, spec = None, None, None
    if site.IsProperty():
        prop = site.GetProperty()
        path = str(prop.GetPath())
        layer, spec = _strongest_spec(prop.GetPrim())
    elif site.IsPrim():
        prim = site.GetPrim()
        path = str(prim.GetPath())
        layer, spec = _strongest_spec(prim)
    if layer is None and site.GetLayer():
        layer = site.GetLayer().identifier
    return [path, layer, spec]


def _input_value(shader, name):
    """An input's value, through connections to interface inputs."""
    inp = shader.GetInput(name)
    if not inp:
        return None
    for attr in inp.GetValueProducingAttributes(False):
        v = attr.Get()
        if v is not None:
            return str(v)
    v = inp.Get()
    return str(v) if v is not None else None


# Shaders that read a texture-coordinate primvar by name: the input naming it.
PRIMVAR_READERS = {"UsdPrimvarReader_float2": "varname", "ND_texcoord_vector2": None,
                   "ND_geompropvalue_vector2": "geomprop"}


def _primvar_reads(material):
    """[(shader path, primvar name)] of the texture-coordinate readers in a material's network."""
    out = []
    for prim in Usd.PrimRange(material.GetPrim()):
        if not prim.IsA(UsdShade.Shader):
            continue
        shader = UsdShade.Shader(prim)
        sid = str(shader.GetShaderId() or "")
        if sid not in PRIMVAR_READERS:
            continue
        name = PRIMVAR_READERS[sid]
        # ND_texcoord_vector2 reads UV set `index` (0: st).
        var = _input_value(shader, name) if name else ("st" if (_input_value(shader, "index") or "0") == "0" else None)
        if var:
            out.append((str(prim.GetPath()), var))
    return out


def lacquer_checks(stage):
    """Lacquer's own USD checks, what UsdValidation does not look at: gprims that bind no
    material (drawn with the fallback material), and texture-coordinate primvars a
    material's reader names that the mesh lacks (its textures are read at (0, 0))."""
    found = []
    pred = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    it = iter(Usd.PrimRange(stage.GetPseudoRoot(), pred))
    for prim in it:
        img = UsdGeom.Imageable(prim)
        if img:
            vis = img.GetVisibilityAttr().Get()
            purpose = img.GetPurposeAttr().Get()
            if vis == UsdGeom.Tokens.invisible or purpose in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
                it.PruneChildren()
                continue
        if not prim.IsA(UsdGeom.Gprim):
            continue
        path = str(prim.GetPath())
        layer, spec = _strongest_spec(prim)
        binding = UsdShade.MaterialBindingAPI(prim)
        mats = []
        mat, _ = binding.ComputeBoundMaterial()
        if mat:
            mats.append(mat)
        for sub in binding.GetMaterialBindSubsets():
            smat, _ = UsdShade.MaterialBindingAPI(sub.GetPrim()).ComputeBoundMaterial()
            if smat:
                mats.append(smat)
        if not mats:
            # A binding whose target is not a Material is the importer's
            # material-binding-unresolved: not reported twice.
            bound = False
            p = prim
            while p and not p.IsPseudoRoot():
                rel = UsdShade.MaterialBindingAPI(p).GetDirectBindingRel()
                if rel and rel.GetTargets():
                    bound = True
                    break
                p = p.GetParent()
            if not bound:
                found.append(["gprim-unbound", path, layer,
                              "%s %s binds no material (nor does any ancestor): it renders with the fallback material"
                              % (prim.GetTypeName(), path), spec])
            continue
        pvapi = UsdGeom.PrimvarsAPI(prim)
        seen = set()
        for m in mats:
            for reader, var in _primvar_reads(m):
                if (var, reader) in seen:
                    continue
                seen.add((var, reader))
                pv = pvapi.FindPrimvarWithInheritance(var)
                if not pv or not pv.HasValue():
                    found.append(["primvar-missing", path, layer,
                                  "%s has no primvar %r, which %s (in material %s) reads as texture coordinates: "
                                  "its textures are sampled at (0, 0)" % (path, var, reader, m.GetPath()), spec])
    return found


def _validators():
    """Every validator usd-core registers (suites left out: their members are listed), loaded once."""
    global _VALIDATORS
    if _VALIDATORS is None:
        from pxr import UsdValidation
        registry = UsdValidation.ValidationRegistry()
        _VALIDATORS = [v for v in registry.GetOrLoadAllValidators() if not v.GetMetadata().isSuite]
    return _VALIDATORS


def list_validators():
    """The registry's validators, without a stage: name, doc, keywords, schema types."""
    out = []
    for v in _validators():
        m = v.GetMetadata()
        out.append({"name": str(m.name), "doc": str(m.doc), "keywords": [str(k) for k in m.GetKeywords()],
                    "schemaTypes": [str(t) for t in m.GetSchemaTypes()], "timeDependent": bool(m.isTimeDependent)})
    out.sort(key=lambda v: v["name"])
    return {"validators": out, "arrays": []}


def _validation_errors(stage):
    """UsdValidation's errors on the stage, every registered validator in one context."""
    from pxr import UsdValidation
    errors = []
    for e in UsdValidation.ValidationContext(_validators()).Validate(stage):
        if e.HasNoError():
            continue
        v = e.GetValidator()
        meta = v.GetMetadata() if v else None
        errors.append({
            "identifier": str(e.GetIdentifier()),
            "validator": str(meta.name) if meta else "",
            "doc": str(meta.doc) if meta else "",
            "severity": ERROR_TYPES.get(e.GetType().name, "warning"),
            "message": str(e.GetMessage()),
            "sites": [_site(s) for s in e.GetSites()],
        })
    # UsdValidation runs its validators in parallel, so their errors come in any order: sorted,
    # the same stage gives the same report every run (CI diffs reports).
    errors.sort(key=lambda e: (e["identifier"], tuple(str(s) for s in e["sites"]), e["message"]))
    return errors


def _error_key(e):
    return (e["identifier"], e["message"], tuple(s[0] or s[1] or "" for s in e["sites"]))


def _finding_key(f):
    return (f[0], f[1], f[3])


def explore_variants(stage, errors, found, cap):
    """`--usd-variants all`: every variant set on the default prim's tree (every root prim's
    when there is no default prim), found on the stage as composed with the authored
    selections; each set's variants other than the selected one, one at a time, the other
    sets left at their selection, validated again. Only findings the authored selection
    does not have are returned, with the selection that produced them. At most `cap`
    variants are validated; `total` says how many there were."""
    seen_errors = {_error_key(e) for e in errors}
    seen_found = {_finding_key(f) for f in found}
    dp = stage.GetDefaultPrim()
    roots = [dp] if dp else list(stage.GetPseudoRoot().GetChildren())
    todo, sets = [], 0
    for root in roots:
        for prim in Usd.PrimRange(root):
            vsets = prim.GetVariantSets()
            for name in vsets.GetNames():
                vs = vsets.GetVariantSet(name)
                selected = vs.GetVariantSelection()
                sets += 1
                todo.extend((str(prim.GetPath()), name, v, selected) for v in vs.GetVariantNames() if v != selected)
    results = []
    stage.SetEditTarget(stage.GetSessionLayer())
    for path, name, variant, selected in todo[:cap]:
        prim = stage.GetPrimAtPath(path)
        if not prim:
            continue
        vs = prim.GetVariantSets().GetVariantSet(name)
        vs.SetVariantSelection(variant)
        try:
            errs = [e for e in _validation_errors(stage) if _error_key(e) not in seen_errors]
            more = [f for f in lacquer_checks(stage) if _finding_key(f) not in seen_found]
        finally:
            # Back to the selection the stage had (the asset's, or --variant's).
            prim = stage.GetPrimAtPath(path)
            vs = prim.GetVariantSets().GetVariantSet(name)
            if selected:
                vs.SetVariantSelection(selected)
            else:
                vs.ClearVariantSelection()
        results.append({"prim": path, "set": name, "variant": variant, "selected": selected,
                        "errors": errs, "lacquer": more})
    return {"sets": sets, "total": len(todo), "explored": len(results),
            "skipped": [[p, n, v] for p, n, v, _ in todo[cap:]], "results": results}


def validate_stage(req):
    """Every validator usd-core registers (UsdValidation's registry, one ValidationContext
    over all of them) run on the composed stage, then Lacquer's own checks; with
    "explore_variants": N, the variants too (explore_variants, at most N)."""
    path = req["path"]
    root = open_root_layer(path)
    check_layer_closure(root, req.get("roots"))
    stage = open_stage(req, root, [])
    # Held until the next validate: its layers stay in Sdf's registry, so the import of the
    # same stage that follows reads none of them again.
    global _LAST_STAGE
    _LAST_STAGE = stage
    errors = _validation_errors(stage)
    found = lacquer_checks(stage)
    out = {"validators": sorted(str(v.GetMetadata().name) for v in _validators()),
           "errors": errors, "lacquer": found, "arrays": []}
    cap = req.get("explore_variants")
    if cap is not None:
        out["variants"] = explore_variants(stage, errors, found, int(cap))
    return out


def schema_registered():
    """Loads usd-core's schema registry now, while the plugin's folder still exists (it is
    removed after the hello): does it know the layered model's API schema?"""
    try:
        return bool(Usd.SchemaRegistry().FindAppliedAPIPrimDefinition("LacquerLayerAPI"))
    except Exception:
        return False


def main():
    hello = {"bridge": "lacquer-usd", "protocol": PROTOCOL, "usd": ".".join(map(str, Usd.GetVersion())),
             "schema": schema_registered()}
    send(json.dumps(hello).encode())
    import_sleep = float(os.environ.get("LACQUER_BRIDGE_TEST_IMPORT_SLEEP") or 0) if TEST_OPS else 0
    while True:
        req = recv()
        if req is None or req.get("op") == "quit":
            # Out at once: the interpreter's own teardown (usd-core's registries, every
            # module) takes longer than the rest of a small request, and holds nothing to save.
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(0)
        op = req.get("op")
        blob = Blob()
        try:
            if op == "import":
                if import_sleep > 0:  # tests only: a slow stage
                    time.sleep(import_sleep)
                header, blob = import_stage(req)
            elif op == "validate":
                header = validate_stage(req)
            elif op == "validators":
                header = list_validators()
            elif op == "sleep" and TEST_OPS:  # tests: a request that never answers in time
                time.sleep(float(req.get("seconds", 60)))
                header = {"arrays": []}
            elif op == "crash" and TEST_OPS:  # tests: the bridge dies mid-request
                os._exit(3)
            elif op == "modules" and TEST_OPS:  # tests: MaterialX is imported only when a .mtlx is met
                header = {"materialx": "MaterialX" in sys.modules, "arrays": []}
            elif op == "access" and TEST_OPS:  # tests: the rule held to the Rust side's cases
                header = {"verdicts": [access_refusal(p, req.get("roots")) for p in req["paths"]], "arrays": []}
            else:
                header = {"error": {"kind": "protocol", "message": "unknown op %r" % op}, "arrays": []}
        except BridgeError as e:
            header = {"error": {"kind": e.kind, "message": str(e)}, "arrays": []}
            blob = Blob()
        except Tf.ErrorException as e:
            header = {"error": {"kind": "stage", "message": tf_message(e)}, "arrays": []}
            blob = Blob()
        except Exception as e:
            import traceback
            header = {"error": {"kind": "bridge", "message": "%s: %s\n%s" % (type(e).__name__, e, traceback.format_exc())},
                      "arrays": []}
            blob = Blob()
        hbytes = json.dumps(header).encode("utf-8")
        total = 4 + len(hbytes) + blob.size
        if total > MAX_FRAME:
            header = {"error": {"kind": "stage", "message": "the stage's arrays come to %d bytes, over the bridge's frame limit of %d"
                                % (total, MAX_FRAME)}, "arrays": []}
            hbytes = json.dumps(header).encode("utf-8")
            blob = Blob()
            total = 4 + len(hbytes)
        write_all(MAGIC + struct.pack("<II", total, len(hbytes)) + hbytes)
        for p in blob.parts:
            write_all(p)


main()
