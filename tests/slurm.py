"""A single-node Slurm cluster on loopback, for tests: munged, MariaDB, slurmdbd, slurmctld and
slurmd from Debian's packages (.ci/run installs them where they are missing), every file under
one temporary directory, every daemon a child process in the foreground, stopped by
:meth:`Cluster.stop`.

Accounting (slurmdbd) is part of it: submitit polls ``sacct`` for a job that has left the
queue, and without accounting a cancelled job leaves its submitter waiting forever."""

from __future__ import annotations

import os
import pwd
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

NAME = "cogtest"  # the cluster
PARTITION = "debug"
MAX_TIME_MIN = 30  # the partition's MaxTime: a job asking for more stays pending (PartitionTimeLimit)
NODE = "cognode"
PROGRAMS = (
    "munged",
    "mariadbd",
    "mariadb-install-db",
    "mariadb",
    "slurmdbd",
    "slurmctld",
    "slurmd",
    "sacctmgr",
    "sbatch",
    "squeue",
    "sacct",
    "scancel",
    "sinfo",
)
PACKAGES = "slurm-wlm slurmdbd munge mariadb-server"


def missing() -> str | None:
    """Why this machine cannot run the cluster (programs missing, not root), or None."""
    gone = [p for p in PROGRAMS if shutil.which(p) is None and not Path("/usr/sbin", p).exists()]
    if gone:
        return f"no {', '.join(gone)} (Debian's {PACKAGES}; .ci/run installs them as root)"
    if os.geteuid() != 0:
        return "not root: the daemons run as root (SlurmUser=root) and munged as the munge user"
    try:
        pwd.getpwnam("munge")
    except KeyError:
        return "no 'munge' user to run munged as (Debian's munge package makes it)"
    return None


def _program(name: str) -> str:
    return shutil.which(name) or str(Path("/usr/sbin", name))


def _free_ports(n: int) -> list[int]:
    sockets = [socket.socket() for _ in range(n)]
    for s in sockets:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in sockets]
    for s in sockets:
        s.close()
    return ports


class Cluster:
    """The running cluster: ``env`` (``SLURM_CONF`` for every client, submitit's included),
    ``root`` (its temporary directory), ``partition``; :meth:`stop` ends every daemon."""

    def __init__(self) -> None:
        self.root = Path(tempfile.mkdtemp(prefix="slurm-"))  # short: a unix socket's path is at most 107 bytes
        self.partition = PARTITION
        self.daemons: list[tuple[str, subprocess.Popen]] = []
        self.env = {**os.environ, "SLURM_CONF": str(self.root / "etc" / "slurm.conf")}
        self.bring_up_s = 0.0

    def _start(self, name: str, argv: list[str], user: str | None = None) -> None:
        with open(self.root / f"{name}.out", "wb") as log:  # the child keeps its own descriptor
            proc = subprocess.Popen(
                argv, stdout=log, stderr=subprocess.STDOUT, env=self.env, cwd=self.root, user=user, group=user
            )
        self.daemons.append((name, proc))

    def _until(self, what: str, ready, timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for name, proc in self.daemons:
                if proc.poll() is not None:
                    raise RuntimeError(f"{name} exited ({proc.returncode}) waiting for {what}: {self.tail(name)}")
            if ready():
                return
            time.sleep(0.2)
        raise RuntimeError(f"timed out waiting for {what}; {self.tails()}")

    def tail(self, name: str, lines: int = 15) -> str:
        text = ""
        for path in (self.root / f"{name}.out", self.root / "log" / f"{name}.log"):
            if path.exists():
                text += "\n".join(path.read_text(errors="replace").splitlines()[-lines:]) + "\n"
        return text

    def tails(self) -> str:
        return "\n".join(f"--- {name}\n{self.tail(name)}" for name, _ in self.daemons)

    def run(self, *argv: str, check: bool = True, timeout: float = 60) -> subprocess.CompletedProcess:
        return subprocess.run(argv, env=self.env, capture_output=True, text=True, timeout=timeout, check=check)

    def start(self) -> Cluster:
        started = time.monotonic()
        r = self.root
        for sub in ("etc", "log", "munge", "mysql", "state", "spool", "run"):
            (r / sub).mkdir()
        os.chmod(r, 0o755)  # munged (as munge) walks into its socket's directory
        mysql_port, dbd_port, ctld_port, slurmd_port = _free_ports(4)
        munge = pwd.getpwnam("munge")

        # munged, as the munge user, with its own key, socket, PID, seed and log files
        key = r / "munge" / "munge.key"
        key.write_bytes(os.urandom(1024))
        os.chmod(key, 0o400)
        for path in (r / "munge", key):
            os.chown(path, munge.pw_uid, munge.pw_gid)
        os.chmod(r / "munge", 0o755)
        socket_path = r / "munge" / "munge.socket.2"
        self._start(
            "munged",
            [
                _program("munged"), "--foreground", "--force",
                f"--key-file={key}", f"--socket={socket_path}", f"--pid-file={r / 'munge' / 'munged.pid'}",
                f"--seed-file={r / 'munge' / 'munged.seed'}", f"--log-file={r / 'munge' / 'munged.log'}",
            ],
            user="munge",
        )  # fmt: skip
        self._until("munged's socket", socket_path.exists)

        # MariaDB on 127.0.0.1, its files under the directory, and the accounting database's user
        self.run(
            _program("mariadb-install-db"), "--no-defaults", "--user=root", f"--datadir={r / 'mysql'}",
            "--auth-root-authentication-method=socket", "--skip-test-db", timeout=120,
        )  # fmt: skip
        db_socket = r / "run" / "mysqld.sock"
        self._start(
            "mariadbd",
            [
                _program("mariadbd"), "--no-defaults", "--user=root", f"--datadir={r / 'mysql'}",
                f"--socket={db_socket}", f"--port={mysql_port}", "--bind-address=127.0.0.1",
                f"--pid-file={r / 'run' / 'mysqld.pid'}", f"--log-error={r / 'log' / 'mariadbd.log'}",
                "--innodb-buffer-pool-size=64M", "--skip-name-resolve",
            ],
        )  # fmt: skip
        self._until("MariaDB's socket", db_socket.exists)
        sql = (
            "CREATE DATABASE slurm_acct_db; CREATE USER 'slurm'@'127.0.0.1' IDENTIFIED BY 'slurm'; "
            "GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1'; FLUSH PRIVILEGES;"
        )
        self.run(_program("mariadb"), "--no-defaults", f"--socket={db_socket}", "-u", "root", "-e", sql)

        auth = f"AuthType=auth/munge\nAuthInfo=socket={socket_path}\n"
        dbd_conf = r / "etc" / "slurmdbd.conf"
        dbd_conf.write_text(
            auth
            + f"DbdHost=localhost\nDbdAddr=127.0.0.1\nDbdPort={dbd_port}\nSlurmUser=root\n"
            + f"StorageType=accounting_storage/mysql\nStorageHost=127.0.0.1\nStoragePort={mysql_port}\n"
            + "StorageUser=slurm\nStoragePass=slurm\nStorageLoc=slurm_acct_db\n"
            + f"PidFile={r / 'run' / 'slurmdbd.pid'}\nLogFile={r / 'log' / 'slurmdbd.log'}\n"
        )
        os.chmod(dbd_conf, 0o600)  # slurmdbd refuses a config others can read (it holds the password)
        cpus = os.cpu_count() or 1
        memory_mb = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2**20 * 3 // 4
        (r / "etc" / "slurm.conf").write_text(
            auth
            + f"ClusterName={NAME}\nSlurmctldHost=localhost(127.0.0.1)\n"
            + f"SlurmctldPort={ctld_port}\nSlurmdPort={slurmd_port}\nSlurmUser=root\nSlurmdUser=root\n"
            + f"StateSaveLocation={r / 'state'}\nSlurmdSpoolDir={r / 'spool'}\n"
            + f"SlurmctldPidFile={r / 'run' / 'slurmctld.pid'}\nSlurmdPidFile={r / 'run' / 'slurmd.pid'}\n"
            + f"SlurmctldLogFile={r / 'log' / 'slurmctld.log'}\nSlurmdLogFile={r / 'log' / 'slurmd.log'}\n"
            # no cgroups in a container: processes tracked by their parents, tasks not bound
            + "ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nMpiDefault=none\n"
            + "SelectType=select/cons_tres\nSelectTypeParameters=CR_Core_Memory\n"
            + "AccountingStorageType=accounting_storage/slurmdbd\nAccountingStorageHost=127.0.0.1\n"
            + f"AccountingStoragePort={dbd_port}\nJobAcctGatherType=jobacct_gather/none\n"
            # the connections to slurmdbd take munged's socket from here, not from AuthInfo
            + f"AccountingStoragePass={socket_path}\n"
            + "ReturnToService=2\nSchedulerType=sched/backfill\nInactiveLimit=0\nKillWait=5\nMinJobAge=30\n"
            + f"NodeName={NODE} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory={memory_mb} State=UNKNOWN\n"
            + f"PartitionName={PARTITION} Nodes={NODE} Default=YES MaxTime={MAX_TIME_MIN} State=UP\n"
        )

        self._start("slurmdbd", [_program("slurmdbd"), "-D"])
        self._until("slurmdbd", lambda: self.run("sacctmgr", "-n", "list", "cluster", check=False).returncode == 0)
        self.run("sacctmgr", "-i", "add", "cluster", NAME)
        self._start("slurmctld", [_program("slurmctld"), "-D", "-i"])
        self._until("slurmctld", lambda: self.run("sinfo", "-h", check=False).returncode == 0)
        self._start("slurmd", [_program("slurmd"), "-D", "-N", NODE])
        self._until(
            "an idle node",
            lambda: self.run("sinfo", "-h", "-o", "%T", check=False).stdout.strip() == "idle",
            timeout_s=90,
        )
        self.bring_up_s = time.monotonic() - started
        return self

    def stop(self) -> None:
        """Cancel every job, then end the daemons, last started first (SIGTERM, then SIGKILL)."""
        if any(name == "slurmctld" and proc.poll() is None for name, proc in self.daemons):
            self.run("scancel", "--full", "-u", "root", check=False)
        for _, proc in reversed(self.daemons):
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(timeout=10)
        self.daemons.clear()
        shutil.rmtree(self.root, ignore_errors=True)
