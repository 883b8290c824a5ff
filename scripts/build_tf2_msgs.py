#!/usr/bin/env python3
"""Build and install ``tf2_msgs/msg/TFMessage`` into the ROS 2 Jazzy venv without ament.

No ``tf2_msgs`` wheel exists on PyPI, but the venv carries the rosidl generators, the
headers and the shared libraries of its dependencies (geometry_msgs, std_msgs,
builtin_interfaces).  This script

1. writes ``TFMessage.msg`` (tf2_msgs, Jazzy) and its ``.idl`` (the rosidl_adapter output,
   written here because rosidl_adapter needs catkin_pkg, which is not installed),
2. runs the installed generators directly, as rosidl_cmake would: type description
   (JSON + RIHS01 hash), C structs, typesupport C / FastRTPS C / introspection C, Python,
3. compiles the five C/C++ libraries and the three Python extension modules with
   gcc/g++ (no cmake, no ament), and
4. installs them next to geometry_msgs's: ``<venv>/lib/libtf2_msgs__*.so``,
   ``<site-packages>/tf2_msgs/``, ``<venv>/include/tf2_msgs/``, ``<venv>/share/tf2_msgs/``
   and the ament resource index entries, plus a ``dist-info`` whose RECORD lists every
   file (so ``pip uninstall ros-tf2-msgs-local`` removes it again).

At run time nothing has to be set by hand: the venv's ``ros_wheels_bootstrapper.pth``
re-executes Python with ``<venv>/lib`` on LD_LIBRARY_PATH, which is where rosidl_typesupport_c
looks up ``libtf2_msgs__rosidl_typesupport_fastrtps_c.so`` by name (the libraries also carry a
RUNPATH to that directory).

Run it with the venv's interpreter:  ``<venv>/bin/python scripts/build_tf2_msgs.py``
(``--force`` rebuilds although the installed build is current; ``--check`` only reports).
It is idempotent: a second run with the same inputs does nothing.
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

PKG = 'tf2_msgs'
DIST = 'ros_tf2_msgs_local'
VERSION = '0.36.0'  # the Jazzy series of tf2_msgs (geometry2 0.36.x); TFMessage.msg is the same throughout
MSG_TEXT = 'geometry_msgs/TransformStamped[] transforms\n'
IDL_TEXT = """\
// generated from rosidl_adapter/resource/msg.idl.em
// with input from tf2_msgs/msg/TFMessage.msg
// generated code does not contain a copyright notice

#include "geometry_msgs/msg/TransformStamped.idl"

module tf2_msgs {
  module msg {
    struct TFMessage {
      sequence<geometry_msgs::msg::TransformStamped> transforms;
    };
  };
};
"""
# interface dependencies (transitively) whose .idl/.json the generators read
DEPS = ('geometry_msgs', 'std_msgs', 'builtin_interfaces')
TYPESUPPORTS = ('rosidl_typesupport_c', 'rosidl_typesupport_fastrtps_c',
                'rosidl_typesupport_introspection_c')
# RIHS01 type hash of tf2_msgs/msg/TFMessage in ROS 2 Jazzy (rosbags' Stores.ROS2_JAZZY computes the same): the
# generated type description must reproduce it, or peers built from the real package would not match ours
EXPECTED_RIHS01 = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'
BUILD_STAMP_KEYS = ('script_sha256', 'python', 'prefix')


def die(msg: str) -> None:
    print(f'build_tf2_msgs: error: {msg}', file=sys.stderr)
    sys.exit(2)


def sha256_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class Paths:
    def __init__(self, prefix: Path) -> None:
        self.prefix = prefix
        self.lib = prefix / 'lib'
        self.include = prefix / 'include'
        self.share = prefix / 'share'
        self.site = Path(sysconfig.get_paths(vars={'base': str(prefix),
                                                   'platbase': str(prefix)})['purelib'])
        self.index = self.share / 'ament_index' / 'resource_index'
        self.dist_info = self.site / f'{DIST}-{VERSION}.dist-info'


def check_environment(p: Paths) -> None:
    if sys.prefix == sys.base_prefix:
        die('run this with the venv interpreter, e.g. /work/main/.venv/bin/python '
            'scripts/build_tf2_msgs.py (sys.prefix is not a venv)')
    for tool in ('gcc', 'g++'):
        if shutil.which(tool) is None:
            die(f'{tool} not found on PATH (needed to compile the message libraries)')
    needed = [p.lib / f'lib{d}__rosidl_{k}.so' for d in DEPS
              for k in ('generator_c', 'generator_py', 'typesupport_c',
                        'typesupport_fastrtps_c', 'typesupport_introspection_c')]
    needed += [p.share / d / 'msg' for d in DEPS]
    needed += [p.include / 'rosidl_runtime_c', p.include / 'fastcdr',
               Path(sysconfig.get_paths()['include']) / 'Python.h']
    missing = [str(x) for x in needed if not x.exists()]
    if missing:
        die('missing in the venv: ' + ', '.join(missing))


# ---------------------------------------------------------------- generation

def write_args(tmp: Path, name: str, **kwargs) -> str:
    path = tmp / f'{name}_args.json'
    path.write_text(json.dumps(kwargs, indent=1))
    return str(path)


def generate(p: Paths, src: Path, gen: Path) -> dict[str, Path]:
    """Run the installed generators the way rosidl_cmake does; return the output roots."""
    os.environ.setdefault('AMENT_PREFIX_PATH', str(p.prefix))  # for the generators only
    from rosidl_generator_c import generate_c
    from rosidl_generator_py import generate_py
    from rosidl_generator_type_description import generate_type_hash
    from rosidl_typesupport_c import generate_c as generate_ts_c
    from rosidl_typesupport_fastrtps_c import generate_typesupport_fastrtps_c
    from rosidl_typesupport_introspection_c import generate_c as generate_introspection_c

    idl_tuple = f'{src}:msg/TFMessage.idl'
    deps = sorted(f'{d}:{f}' for d in DEPS for f in (p.share / d / 'msg').glob('*.idl'))
    out = {k: gen / k for k in ('type_description', 'c', 'typesupport_c', 'fastrtps_c',
                                'introspection_c', 'py')}

    def common(name: str, template_pkg: str) -> dict:
        return {
            'package_name': PKG,
            'output_dir': str(out[name] / PKG),
            'template_dir': str(p.share / template_pkg / 'resource'),
            'idl_tuples': [idl_tuple],
            'ros_interface_dependencies': deps,
            'target_dependencies': [],
        }

    tmp = gen / 'args'
    tmp.mkdir(parents=True, exist_ok=True)

    # type description JSON + RIHS01 hash (Jazzy)
    generate_type_hash(write_args(
        tmp, 'type_description',
        **common('type_description', 'rosidl_generator_type_description'),
        include_paths=[f'{d}:{p.share / d}' for d in DEPS]))
    json_file = out['type_description'] / PKG / 'msg' / 'TFMessage.json'
    got = json.loads(json_file.read_text())['type_hashes'][0]['hash_string']
    if got != EXPECTED_RIHS01:
        die(f'generated type hash {got} differs from the Jazzy one {EXPECTED_RIHS01}')
    tuples = [f'msg/TFMessage.idl:{json_file}']

    # C structs, functions, type description code; its visibility header comes from a .in file
    c_args = common('c', 'rosidl_generator_c')
    generate_c(write_args(tmp, 'c', **c_args, type_description_tuples=tuples,
                          ros_interface_files=[str(src / 'msg' / 'TFMessage.msg')]))
    for name, tpkg in (('c', 'rosidl_generator_c'),
                       ('fastrtps_c', 'rosidl_typesupport_fastrtps_c'),
                       ('introspection_c', 'rosidl_typesupport_introspection_c')):
        template = p.share / tpkg / 'resource' / f'{tpkg}__visibility_control.h.in'
        if template.exists():
            text = template.read_text().replace('@PROJECT_NAME@', PKG) \
                .replace('@PROJECT_NAME_UPPER@', PKG.upper())
            dest = out[name] / PKG / 'msg' / f'{tpkg}__visibility_control.h'
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_text(text)

    generate_ts_c(write_args(tmp, 'typesupport_c', **common('typesupport_c', 'rosidl_typesupport_c'),
                             type_description_tuples=tuples),
                  list(TYPESUPPORTS[1:]))
    generate_typesupport_fastrtps_c(write_args(
        tmp, 'fastrtps_c', **common('fastrtps_c', 'rosidl_typesupport_fastrtps_c'),
        type_description_tuples=tuples))
    generate_introspection_c(write_args(
        tmp, 'introspection_c', **common('introspection_c', 'rosidl_typesupport_introspection_c'),
        type_description_tuples=tuples))
    generate_py(write_args(tmp, 'py', **common('py', 'rosidl_generator_py'),
                           type_description_tuples=tuples),
                list(TYPESUPPORTS))
    (out['py'] / PKG / '__init__.py').write_text('')
    return out


# ---------------------------------------------------------------- compilation

def run(cmd: list[str], what: str) -> None:
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        print(' '.join(cmd), file=sys.stderr)
        print(res.stdout + res.stderr, file=sys.stderr)
        die(f'compilation of {what} failed (exit {res.returncode}); command and output above')


def compile_all(p: Paths, out: dict[str, Path], build: Path) -> dict[str, Path]:
    """Compile the libraries (into build/lib) and extension modules (into build/py)."""
    import numpy

    inc = [f'-I{out[k]}' for k in ('c', 'fastrtps_c', 'introspection_c')]
    inc += [f'-I{p.include}'] + [f'-I{d}' for d in sorted(p.include.iterdir()) if d.is_dir()]
    inc += [f'-I{sysconfig.get_paths()["include"]}', f'-I{numpy.get_include()}']
    blib = build / 'lib'
    blib.mkdir(parents=True, exist_ok=True)
    base = ['-O2', '-fPIC', '-shared', '-Wall', '-Wno-unused-function', '-Wno-unused-variable']
    link = [f'-L{blib}', f'-L{p.lib}', f'-Wl,-rpath-link,{p.lib}', '-Wl,--as-needed', '-Wl,--no-undefined']
    link += [f'-Wl,-rpath-link,{d}' for d in sorted(p.site.glob('ros_*.libs'))]

    def so(compiler: str, sources: list[Path], libs: list[str], defines: list[str],
           dest: Path, rpath: str, allow_undefined: bool = False) -> Path:
        flags = list(base)
        if compiler == 'g++':
            flags.append('-std=c++17')
        lnk = [x for x in link if not (allow_undefined and x == '-Wl,--no-undefined')]
        cmd = [compiler, *flags, *[f'-D{d}' for d in defines], *inc, '-o', str(dest),
               *lnk, f'-Wl,-rpath,{rpath}', *map(str, sources), *[f'-l{x}' for x in libs]]
        run(cmd, dest.name)
        return dest

    c_dir = out['c'] / PKG / 'msg' / 'detail'
    dep_gen_c = [f'{d}__rosidl_generator_c' for d in DEPS]
    built = {}
    built['generator_c'] = so(
        'gcc',
        [c_dir / f'tf_message__{x}.c' for x in ('description', 'functions', 'type_support')],
        [*dep_gen_c, 'rosidl_runtime_c', 'rcutils'],
        [f'ROSIDL_GENERATOR_C_BUILDING_DLL_{PKG}'],
        blib / f'lib{PKG}__rosidl_generator_c.so', '$ORIGIN')
    built['typesupport_introspection_c'] = so(
        'gcc',
        [out['introspection_c'] / PKG / 'msg' / 'detail' / 'tf_message__type_support.c'],
        [f'{PKG}__rosidl_generator_c', *dep_gen_c,
         *[f'{d}__rosidl_typesupport_introspection_c' for d in DEPS],
         'rosidl_typesupport_introspection_c', 'rosidl_runtime_c', 'rcutils'],
        [f'ROSIDL_TYPESUPPORT_INTROSPECTION_C_BUILDING_DLL_{PKG}'],
        blib / f'lib{PKG}__rosidl_typesupport_introspection_c.so', '$ORIGIN')
    built['typesupport_fastrtps_c'] = so(
        'g++',
        [out['fastrtps_c'] / PKG / 'msg' / 'detail' / 'tf_message__type_support_c.cpp'],
        [f'{PKG}__rosidl_generator_c', *dep_gen_c,
         *[f'{d}__rosidl_typesupport_fastrtps_c' for d in DEPS],
         'rosidl_typesupport_fastrtps_c', 'rosidl_typesupport_fastrtps_cpp',
         'rosidl_dynamic_typesupport', 'rosidl_runtime_c', 'rcutils', 'fastcdr'],
        [f'ROSIDL_TYPESUPPORT_FASTRTPS_C_BUILDING_DLL_{PKG}'],
        blib / f'lib{PKG}__rosidl_typesupport_fastrtps_c.so', '$ORIGIN')
    built['typesupport_c'] = so(
        'g++',
        [out['typesupport_c'] / PKG / 'msg' / 'tf_message__type_support.cpp'],
        [f'{PKG}__rosidl_generator_c', 'rosidl_typesupport_c', 'rosidl_runtime_c',
         'rcpputils', 'rcutils'],
        [f'ROSIDL_TYPESUPPORT_C_BUILDING_DLL_{PKG}'],
        blib / f'lib{PKG}__rosidl_typesupport_c.so', '$ORIGIN')
    # Python C conversion functions (Python symbols come from the interpreter: no libpython)
    built['generator_py'] = so(
        'gcc',
        [out['py'] / PKG / 'msg' / '_tf_message_s.c'],
        [f'{PKG}__rosidl_generator_c', f'{PKG}__rosidl_typesupport_c',
         *[f'{d}__rosidl_generator_py' for d in DEPS], *dep_gen_c,
         'rosidl_runtime_c', 'rcutils'],
        [], blib / f'lib{PKG}__rosidl_generator_py.so', '$ORIGIN', allow_undefined=True)
    bpy = build / 'py'
    bpy.mkdir(parents=True, exist_ok=True)
    for ts in TYPESUPPORTS:
        extra = [f'{PKG}__{ts}'] if ts != 'rosidl_typesupport_c' else []
        built[f'ext_{ts}'] = so(
            'gcc',
            [out['py'] / PKG / f'_{PKG}_s.ep.{ts}.c'],
            [f'{PKG}__rosidl_generator_py', *extra, f'{PKG}__rosidl_typesupport_c',
             f'{PKG}__rosidl_generator_c', 'rmw', 'rosidl_runtime_c', 'rcutils'],
            [], bpy / f'{PKG}_s__{ts}.so', '$ORIGIN/../../..', allow_undefined=True)
    return built


# ---------------------------------------------------------------- installation

def install(p: Paths, src: Path, out: dict[str, Path], built: dict[str, Path],
            stamp: dict) -> list[Path]:
    """Copy everything into the venv; return the installed files."""
    files: dict[Path, bytes] = {}
    for key, path in built.items():
        dest = (p.site / PKG / path.name) if key.startswith('ext_') else (p.lib / path.name)
        files[dest] = path.read_bytes()
    pysrc = out['py'] / PKG
    for f in sorted(pysrc.rglob('*')):
        if f.is_file() and (f.suffix == '.py' or f.suffix == '.c'):
            files[p.site / PKG / f.relative_to(pysrc)] = f.read_bytes()
    for k in ('c', 'fastrtps_c', 'introspection_c'):
        root = out[k] / PKG
        for f in sorted(root.rglob('*')):
            if f.is_file() and f.suffix in ('.h', '.hpp', '.c', '.cpp'):
                files[p.include / PKG / PKG / f.relative_to(root)] = f.read_bytes()
    share = p.share / PKG
    files[share / 'msg' / 'TFMessage.msg'] = (src / 'msg' / 'TFMessage.msg').read_bytes()
    files[share / 'msg' / 'TFMessage.idl'] = (src / 'msg' / 'TFMessage.idl').read_bytes()
    files[share / 'msg' / 'TFMessage.json'] = \
        (out['type_description'] / PKG / 'msg' / 'TFMessage.json').read_bytes()
    files[share / 'package.xml'] = PACKAGE_XML.encode()
    files[p.index / 'packages' / PKG] = b''
    files[p.index / 'rosidl_interfaces' / PKG] = b'msg/TFMessage.idl\nmsg/TFMessage.msg'
    files[p.index / 'package_run_dependencies' / PKG] = \
        b'builtin_interfaces;geometry_msgs;std_msgs;rosidl_default_runtime'
    files[p.index / 'parent_prefix_path' / PKG] = b''
    files[p.site / PKG / 'BUILD_STAMP.json'] = json.dumps(stamp, indent=1).encode()

    uninstall(p, quiet=True)
    for dest, data in files.items():
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = dest.with_name(dest.name + '.tmp')
        tmp.write_bytes(data)
        if dest.suffix == '.so':
            tmp.chmod(0o755)
        os.replace(tmp, dest)
    write_dist_info(p, sorted(files))
    return sorted(files)


PACKAGE_XML = f"""<?xml version="1.0"?>
<package format="3">
  <name>{PKG}</name>
  <version>{VERSION}</version>
  <description>tf2_msgs/msg/TFMessage only, generated and compiled locally by
    scripts/build_tf2_msgs.py from the rosidl tools in this venv.</description>
  <maintainer email="none@example.com">fcp_walker</maintainer>
  <license>BSD-3-Clause</license>
  <depend>geometry_msgs</depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export><build_type>ament_cmake</build_type></export>
</package>
"""


def write_dist_info(p: Paths, files: list[Path]) -> None:
    d = p.dist_info
    d.mkdir(parents=True, exist_ok=True)
    (d / 'METADATA').write_text(
        f'Metadata-Version: 2.1\nName: {DIST}\nVersion: {VERSION}\n'
        'Summary: tf2_msgs/msg/TFMessage built locally by scripts/build_tf2_msgs.py\n')
    (d / 'INSTALLER').write_text('build_tf2_msgs.py\n')
    (d / 'top_level.txt').write_text(f'{PKG}\n')
    rows = []
    for f in [*files, d / 'METADATA', d / 'INSTALLER', d / 'top_level.txt']:
        digest = base64.urlsafe_b64encode(hashlib.sha256(f.read_bytes()).digest())
        rows.append(f'{os.path.relpath(f, p.site)},sha256={digest.decode().rstrip("=")},'
                    f'{f.stat().st_size}')
    rows.append(f'{os.path.relpath(d / "RECORD", p.site)},,')
    (d / 'RECORD').write_text('\n'.join(rows) + '\n')


def uninstall(p: Paths, quiet: bool = False) -> None:
    """Remove the files listed in a previous RECORD (and the dist-info itself)."""
    dirs = {p.site / PKG}
    for rec in p.site.glob(f'{DIST}-*.dist-info/RECORD'):
        for line in rec.read_text().splitlines():
            rel = line.split(',')[0]
            if rel:
                f = Path(os.path.normpath(p.site / rel))
                if f.is_file():
                    f.unlink()
                dirs.add(f.parent)
        shutil.rmtree(rec.parent)
    for cache in (p.site / PKG).rglob('__pycache__'):
        shutil.rmtree(cache, ignore_errors=True)
        dirs.add(cache.parent)
    # remove the directories that became empty (tf2_msgs/, share/tf2_msgs/, include/tf2_msgs/...), never the prefix
    for d in sorted(dirs, key=lambda x: len(x.parts), reverse=True):
        while d != p.prefix and p.prefix in d.parents and d.is_dir() and not any(d.iterdir()):
            d.rmdir()
            d = d.parent
    if not quiet:
        print('build_tf2_msgs: removed tf2_msgs from', p.prefix)


def current_stamp(p: Paths) -> dict:
    return {'script_sha256': sha256_file(Path(__file__)), 'python': sys.version.split()[0],
            'prefix': str(p.prefix)}


def installed_stamp(p: Paths) -> dict | None:
    f = p.site / PKG / 'BUILD_STAMP.json'
    try:
        data = json.loads(f.read_text())
    except (OSError, ValueError):
        return None
    rec = p.dist_info / 'RECORD'
    if not rec.exists():
        return None
    for line in rec.read_text().splitlines():
        rel = line.split(',')[0]
        if rel and not (p.site / rel).exists():
            return None
    return {k: data.get(k) for k in BUILD_STAMP_KEYS}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--force', action='store_true', help='rebuild even if the build is current')
    ap.add_argument('--check', action='store_true',
                    help='only report whether an up-to-date build is installed (exit 0/1)')
    ap.add_argument('--uninstall', action='store_true', help='remove what this script installed')
    ap.add_argument('--keep-build', metavar='DIR', help='build in DIR and keep it')
    args = ap.parse_args(argv)

    p = Paths(Path(sys.prefix))
    if args.uninstall:
        uninstall(p)
        return 0
    stamp = current_stamp(p)
    up_to_date = installed_stamp(p) == stamp
    if args.check:
        print('build_tf2_msgs: installed and current' if up_to_date
              else 'build_tf2_msgs: not installed or out of date')
        return 0 if up_to_date else 1
    if up_to_date and not args.force:
        print(f'build_tf2_msgs: tf2_msgs already installed in {p.prefix} (use --force to rebuild)')
        return 0
    check_environment(p)

    t0 = time.monotonic()
    work = Path(args.keep_build) if args.keep_build else Path(tempfile.mkdtemp(prefix='tf2_msgs_'))
    try:
        if work.exists() and args.keep_build:
            shutil.rmtree(work)
        src = work / 'src'
        (src / 'msg').mkdir(parents=True)
        (src / 'msg' / 'TFMessage.msg').write_text(MSG_TEXT)
        (src / 'msg' / 'TFMessage.idl').write_text(IDL_TEXT)
        out = generate(p, src, work / 'gen')
        t1 = time.monotonic()
        built = compile_all(p, out, work / 'build')
        t2 = time.monotonic()
        files = install(p, src, out, built, stamp)
    finally:
        if not args.keep_build:
            shutil.rmtree(work, ignore_errors=True)
    t3 = time.monotonic()
    print(f'build_tf2_msgs: installed {len(files)} files into {p.prefix} '
          f'(generate {t1 - t0:.1f} s, compile {t2 - t1:.1f} s, install {t3 - t2:.1f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
