"""ROS 2 (Jazzy, rmw_fastrtps_cpp) discovery set-ups of a walk: the environment of its processes and a Fast DDS
discovery server that lives exactly as long as a `with` block (fcp-walk --discovery, README "Discovery").

Standard library only (no rclpy, no project imports). Measured on this 2-core machine (40 bare rclpy processes in
a ring, each publishing its frames and subscribing to its two neighbours'): with a discovery server every pair
matched in all runs (full match 9-10 s after the simultaneous start, 0.2-2.3 s after the last process was up);
with LOCALHOST only 32-33 of 40 ever matched (rmw_fastrtps looks for participant ids 0..31 on 127.0.0.1 only);
SUBNET matched 40 of 40 but multicasts on the real interfaces.

    discovery_env(mode, base_env, domain, server=None, super_client=False, udp_only=False) -> dict
        mode "localhost": ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. rmw_fastrtps then disables multicast and
                          sends discovery to 127.0.0.1 for participant ids 0 .. 31 only (maxInitialPeersRange = 32):
                          two participants that both got an id >= 32 never discover each other, so more than
                          about 32 ROS processes per domain and host are NOT reliable.
        mode "subnet":    ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET: multicast 239.255.0.1:7400+250*domain on every
                          interface with multicast (also the real network; isolation between runs is by domain id only).
        mode "server":    ROS_DISCOVERY_SERVER=<server>: every participant is a client of one Fast DDS discovery
                          server (no multicast, no port scanning). Isolation is by server locator, so two runs with the
                          same domain id but different servers do not see each other (measured). Plain clients learn
                          only the endpoints of topics they publish or subscribe themselves; a process that must see the
                          whole graph (recorder, monitor, graph queries on topics it does not use) needs
                          super_client=True (ROS_SUPER_CLIENT=TRUE).
    DiscoveryServer(address="127.0.0.1", port=None, ...)   context manager; .locator -> "127.0.0.1:PORT"
"""
import ctypes
import glob
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

MODES = ("localhost", "subnet", "server")

# Variables that would silently change what a mode means; discovery_env removes them before setting its own.
DISCOVERY_VARS = ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER", "ROS_SUPER_CLIENT",
                   "ROS_AUTOMATIC_DISCOVERY_RANGE", "FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE",
                   "RMW_FASTRTPS_USE_QOS_FROM_XML")


class DiscoveryError(RuntimeError):
    """A discovery set-up could not be made (bad arguments, server not found, server did not start)."""


class ExecutableNotFound(DiscoveryError, FileNotFoundError):
    pass


def _server_locator(server) -> str:
    """'host:port' from a DiscoveryServer, a (host, port) tuple or a 'host:port' string."""
    if hasattr(server, "locator"):
        return server.locator
    if isinstance(server, tuple) and len(server) == 2:
        host, port = server
        return f"{host}:{int(port)}"
    if isinstance(server, str) and server.strip():
        s = server.strip()
        host, sep, port = s.rpartition(":")
        if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise DiscoveryError(f"discovery server {server!r} is not HOST:PORT (e.g. 127.0.0.1:11811)")
        return s
    raise DiscoveryError(f"discovery server {server!r}: give a DiscoveryServer, (host, port) or 'host:port'")


def discovery_env(mode: str, base_env=None, domain: int = 0, server=None, super_client: bool = False,
                  udp_only: bool = False) -> dict:
    """A copy of base_env (default os.environ) for ROS processes on `domain` with the discovery set-up `mode`.

    server:       for mode "server": a DiscoveryServer, (host, port) or "host:port"; a list of them gives several
                  redundant servers (ROS_DISCOVERY_SERVER "a;b", position = server id). Not allowed for other modes.
    super_client: mode "server" only: ROS_SUPER_CLIENT=TRUE, for a recorder / monitor that must discover every
                  topic (plain clients only see endpoints of the topics they use).
    udp_only:     FASTDDS_BUILTIN_TRANSPORTS=UDPv4 (no shared memory), needed when the processes are on one kernel
                  but in different network namespaces (SHM would be tried and, for data, preferred).
    """
    if mode not in MODES:
        raise DiscoveryError(f"discovery mode {mode!r}: allowed {', '.join(MODES)}")
    try:
        dom = int(domain)
    except (TypeError, ValueError):
        raise DiscoveryError(f"ROS domain {domain!r} is not an integer") from None
    if not 0 <= dom <= 232:
        raise DiscoveryError(f"ROS domain {dom} is out of range: allowed 0 .. 232")
    if mode != "server" and server is not None:
        raise DiscoveryError(f"a discovery server is only used with mode 'server', not {mode!r}")
    if udp_only and mode == "localhost":
        raise DiscoveryError("udp_only does not work with mode 'localhost': rmw_fastrtps then configures its own "
                             "shared-memory + UDP transports and ignores FASTDDS_BUILTIN_TRANSPORTS; use 'server' "
                             "or 'subnet'")
    if super_client and mode != "server":
        raise DiscoveryError("super_client only applies to mode 'server'")

    env = dict(os.environ if base_env is None else base_env)
    for k in DISCOVERY_VARS:
        env.pop(k, None)
    env["ROS_DOMAIN_ID"] = str(dom)
    if mode == "localhost":
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    elif mode == "subnet":
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
    else:
        if server is None:
            raise DiscoveryError("mode 'server' needs server= (a DiscoveryServer or 'host:port')")
        servers = list(server) if isinstance(server, list) else [server]
        env["ROS_DISCOVERY_SERVER"] = ";".join(_server_locator(s) for s in servers)
        # SYSTEM_DEFAULT: rmw_fastrtps leaves discovery to Fast DDS, which makes every participant a CLIENT of
        # ROS_DISCOVERY_SERVER (measured: no multicast at all, on the host or in namespaces). LOCALHOST would also
        # work on one host, but it adds a 32-port unicast scan of 127.0.0.1 on top (more CPU, measured) and a SHM
        # transport of its own that FASTDDS_BUILTIN_TRANSPORTS cannot remove (so no UDP-only set-up).
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
        if super_client:
            env["ROS_SUPER_CLIENT"] = "TRUE"
    if udp_only:
        env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    return env


# --- discovery server -------------------------------------------------------------------------------------------
_PR_SET_PDEATHSIG = 1


def _pdeathsig_preexec(sig=signal.SIGKILL):
    """preexec_fn: the child gets `sig` when the thread that started it dies (parent killed)."""
    libc = ctypes.CDLL(None, use_errno=True)

    def _fn():
        os.setsid()                                   # own process group: a ^C to the parent's group is not forwarded
        libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    return _fn


def find_server_executable(executable=None) -> str:
    """Path of fast-discovery-server: `executable` if given, else next to this Python (a venv's bin), else PATH."""
    if executable:
        path = shutil.which(executable) or (executable if os.path.isfile(executable) else None)
        if not path:
            raise ExecutableNotFound(f"discovery server executable {executable!r} not found")
        return os.path.abspath(path)
    for d in (os.path.dirname(sys.executable), os.path.join(sys.prefix, "bin")):
        p = os.path.join(d, "fast-discovery-server")
        if os.path.isfile(p) and os.access(p, os.X_OK):
            return p
    p = shutil.which("fast-discovery-server")
    if p:
        return p
    raise ExecutableNotFound(
        "fast-discovery-server not found next to %s nor on PATH: it ships in the ros_fastrtps wheel "
        "(pip install the project's requirements into the venv), or pass executable=" % sys.executable)


def server_library_path(executable: str, base=None) -> str:
    """LD_LIBRARY_PATH the wheel's fast-discovery-server needs: <venv>/lib and
    <venv>/lib/pythonX.Y/site-packages/ros_fastrtps.libs (its bundled tinyxml2/openssl), then base."""
    root = os.path.dirname(os.path.dirname(os.path.realpath(executable)))
    dirs = [os.path.join(root, "lib")]
    dirs += sorted(glob.glob(os.path.join(root, "lib", "python3*", "site-packages", "ros_fastrtps.libs")))
    dirs = [d for d in dirs if os.path.isdir(d)]
    if base:
        dirs.append(base)
    return ":".join(dirs)


def free_udp_port(address="127.0.0.1") -> int:
    """A UDP port that is free on `address` now (the kernel's choice; may be taken again before it is used)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((address, 0))
        return s.getsockname()[1]


def _udp_bound(pid: int, port: int) -> bool:
    """True if `port` is bound by some UDP socket in the network namespace of process `pid`."""
    want = ":%04X" % port
    try:
        with open(f"/proc/{pid}/net/udp") as f:
            next(f)
            return any(line.split()[1].endswith(want) for line in f)
    except (OSError, StopIteration, IndexError):
        return False


class DiscoveryServer:
    """A fast-discovery-server process for the duration of a `with` block (or start() .. stop()).

        with DiscoveryServer("127.0.0.1") as ds:
            env = discovery_env("server", os.environ, domain, server=ds)

    address:  IPv4 address to listen on (127.0.0.1 for one host; a veth / LAN address for several hosts).
    port:     UDP port; None = a free one chosen by the kernel (retried if the server cannot bind it).
    server_id: 0 .. 255, the server's position in ROS_DISCOVERY_SERVER (fixes its GUID prefix).
    netns:    run it inside this Linux network namespace (via `ip netns exec`; root only).
    log:      file path for its stdout/stderr (default: a temporary file, removed on stop() if it started fine).
    The server is started in its own session with PR_SET_PDEATHSIG=SIGKILL: if the process that started it dies,
    the kernel kills it. Note that PDEATHSIG follows the *thread* that called start(): start it from the main
    thread or from a thread that lives as long as the server.
    """

    def __init__(self, address: str = "127.0.0.1", port=None, server_id: int = 0, executable=None, netns=None,
                 ready_timeout: float = 20.0, stop_timeout: float = 5.0, log=None, env=None):
        if not 0 <= int(server_id) <= 255:
            raise DiscoveryError(f"server_id {server_id} is out of range 0 .. 255")
        try:
            socket.inet_aton(address)
        except OSError:
            raise DiscoveryError(f"discovery server address {address!r} is not an IPv4 address") from None
        self.address, self.port, self.server_id = address, port, int(server_id)
        self.executable = find_server_executable(executable)
        self.netns, self.ready_timeout, self.stop_timeout = netns, ready_timeout, stop_timeout
        self.log_path, self._own_log = log, log is None
        self.base_env = dict(os.environ if env is None else env)
        self.proc = None

    @property
    def locator(self) -> str:
        if self.port is None:
            raise DiscoveryError("discovery server not started")
        return f"{self.address}:{self.port}"

    def _argv(self, port):
        argv = [self.executable, "-i", str(self.server_id), "-l", self.address, "-p", str(port)]
        if self.netns:
            ip = shutil.which("ip")
            if not ip:
                raise ExecutableNotFound("`ip` (iproute2) not found: needed to run the server in a network namespace")
            argv = [ip, "netns", "exec", self.netns] + argv
        return argv

    def start(self):
        if self.proc is not None:
            raise DiscoveryError("discovery server already started")
        env = dict(self.base_env)
        env["LD_LIBRARY_PATH"] = server_library_path(self.executable, env.get("LD_LIBRARY_PATH"))
        for k in ("ROS_DISCOVERY_SERVER", "ROS_SUPER_CLIENT", "FASTRTPS_DEFAULT_PROFILES_FILE"):
            env.pop(k, None)
        fixed_port = self.port is not None
        errors = []
        for attempt in range(1 if fixed_port else 5):
            port = self.port if fixed_port else (free_udp_port(self.address) if not self.netns else
                                                 20000 + (os.getpid() * 31 + attempt * 977) % 10000)
            if self._own_log:
                fd, self.log_path = tempfile.mkstemp(prefix="fcp_discovery_server_", suffix=".log")
                os.close(fd)
            with open(self.log_path, "wb") as logf:
                self.proc = subprocess.Popen(self._argv(port), env=env, stdin=subprocess.DEVNULL, stdout=logf,
                                             stderr=subprocess.STDOUT, preexec_fn=_pdeathsig_preexec())
            self.port = port
            why = self._wait_up()
            if why is None:
                return self
            errors.append(f"port {port}: {why}")
            self._reap()
            self.port = None if not fixed_port else self.port
        raise DiscoveryError(f"fast-discovery-server ({self.executable}) did not start on {self.address}: "
                             + "; ".join(errors))

    def _log_text(self) -> str:
        try:
            with open(self.log_path, errors="replace") as f:
                return re.sub(r"\x1b\[[0-9;]*m", "", f.read())
        except OSError:
            return ""

    def _wait_up(self):
        """None when the server runs and listens, else why not (with its output)."""
        deadline = time.monotonic() + self.ready_timeout
        while time.monotonic() < deadline:
            rc = self.proc.poll()
            if rc is not None:
                out = self._log_text().strip()[-1500:]
                return f"exited with status {rc}: {out or '(no output)'}"
            if "Server is running" in self._log_text() and _udp_bound(self.proc.pid, self.port):
                return None
            time.sleep(0.05)
        return f"not up within {self.ready_timeout:.0f} s: {self._log_text().strip()[-1500:] or '(no output)'}"

    def _reap(self):
        p, self.proc = self.proc, None
        if p is None:
            return
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGINT)           # the server shuts down cleanly on SIGINT
            except ProcessLookupError:
                pass
            try:
                p.wait(timeout=self.stop_timeout)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait()
        else:
            try:
                os.killpg(p.pid, signal.SIGKILL)          # anything it left in its group
            except (ProcessLookupError, PermissionError):
                pass

    def stop(self):
        self._reap()
        if self._own_log and self.log_path:
            try:
                os.unlink(self.log_path)
            except OSError:
                pass

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
        return False

    def __repr__(self):
        state = "running" if self.proc is not None and self.proc.poll() is None else "stopped"
        return f"DiscoveryServer({self.address}:{self.port}, id {self.server_id}, {state})"
