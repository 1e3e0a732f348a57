"""One law's closed loop in the demo: the plant, generator and controller processes (from the
shipped launch file, on their own ``ROS_DOMAIN_ID``), the recorder and the monitor in this
process, and the phases discovering -> starting -> running -> done."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from rclpy.logging import LoggingSeverity

from robot_dynamics.apps.demo.monitor import Monitor
from robot_dynamics.apps.launcher import Launch
from robot_dynamics.exceptions import RobotDynamicsError
from robot_dynamics.nodes.mcap_recorder import Recorder
from robot_dynamics.ros_env import localhost_environment

RECORDED_TOPICS = ('joint_states', 'setpoint', 'effort_commands', 'controller_state', 'controller_terms',
                   'trajectory')


def recorded_topics(joint_trajectory=False):
    """The topics a loop's bag holds (absolute); with the plan sent once as a JointTrajectory
    (``--joint-trajectory``) there is no ``setpoint`` stream."""
    return ['/' + t for t in RECORDED_TOPICS if not (joint_trajectory and t == 'setpoint')]


class DemoError(RobotDynamicsError):
    """The demo could not run: the message says what failed and where its logs are."""


@dataclass
class RunResult:
    law: str
    bag: Path
    t_start_ns: int
    t_end_ns: int
    wall_s: float
    sim_s: float
    messages: int
    kp: list
    kd: list
    logs: Path
    notes: list = field(default_factory=list)
    alignment: dict = field(default_factory=dict)


def _tail(path, lines=15):
    try:
        return '\n'.join(Path(path).read_text(errors='replace').splitlines()[-lines:])
    except OSError:
        return '(no log)'


class LoopRun:
    """One law's closed loop: its processes (on their own ``ROS_DOMAIN_ID``), the recorder and the
    monitor in this process, and the phases discovering → starting → running → done, advanced by
    :meth:`poll` (which raises DemoError when something fails)."""

    def __init__(self, demo, law, domain_id):
        self.demo = demo
        self.o = demo.o
        self.law = law
        self.domain_id = domain_id
        self.env = localhost_environment(domain_id=domain_id)
        self.plant, self.generator, self.controller, self.kp, self.kd = demo.node_specs(law)
        self.logs = demo.out / 'logs' / law
        self.bag_path = demo.out / 'bags' / law
        self.launch = Launch([self.plant, self.generator, self.controller], self.env, output=None,
                             log_dir=self.logs, stop_timeout=self.o.stop_timeout)
        self.recorder = self.monitor = self.written = None
        self.phase = 'new'
        self.t0 = self.t_end = None
        self.t_wall = self.t_run = self.sim_wall = None
        self._deadline = None
        self._stopped = False

    def start(self):
        """Recorder and monitor in this process; the generator and the controller first: the
        plant (lock-step) is started once the recorder has subscribed to every topic."""
        self.t_wall = time.monotonic()
        # a namespace per law keeps the in-process node names (and their loggers) apart; the
        # topics are absolute, so they do not move
        self.topics = recorded_topics(self.o.joint_trajectory)
        self.recorder = Recorder(self.bag_path, self.topics, model=self.demo.model_source,
                                 domain_id=self.domain_id, namespace=f'/demo_{self.law}').start()
        self.recorder.node.get_logger().set_level(LoggingSeverity.WARN)   # the demo prints the progress
        self.monitor = Monitor(self.domain_id, name=f'demo_monitor_{self.law}')
        self.launch.start_one(self.generator)
        self.launch.start_one(self.controller)
        self.phase = 'discovering'
        self._deadline = time.monotonic() + self.o.start_timeout

    @property
    def running_for(self) -> float:
        """Wall s since the trajectory started (0 before)."""
        return 0.0 if self.t_run is None else time.monotonic() - self.t_run

    @property
    def simulated(self) -> float:
        """Simulated seconds since the trajectory started (0 before)."""
        if self.phase == 'done':
            return self.o.duration
        if self.t0 is None:
            return 0.0
        return max(0.0, (self.monitor.sim_ns - self.t0) * 1e-9)

    def _all_logs(self):
        return '\n'.join(f'--- {p.name}:\n{_tail(p.log_path)}' for p in self.launch.processes)

    def poll(self):
        if self.phase in ('new', 'done'):
            return
        for p in self.launch.poll():
            raise DemoError(f'{self.law}: {p.name} {p.describe()} during the run; logs in {self.logs}\n'
                            f'--- {p.name}:\n{_tail(p.log_path)}')
        now = time.monotonic()
        if self.phase == 'discovering':
            # the plant's topic (joint_states: the relay's, or the plant's own with the plan sent
            # once) is subscribed when the plant comes up: it waits for the recorder in lock-step
            first = [t for t in self.topics if not (self.o.joint_trajectory and t == '/joint_states')]
            if all(self.recorder.node.subscribed.get(t) for t in first):
                self.launch.start_one(self.plant)
                self.phase = 'starting'
                self._deadline = now + self.o.start_timeout
            elif now > self._deadline:
                raise DemoError(f'{self.law}: timed out after {self.o.start_timeout:g} s waiting for the setpoint '
                                f'generator and the controller to be discovered; logs in {self.logs}\n'
                                + self._all_logs())
        elif self.phase == 'starting':
            if self.monitor.plan_start_ns is not None:
                self.t0 = self.monitor.plan_start_ns
                self.t_end = self.t0 + int(round(self.o.duration * 1e9))
                self.monitor.updated = now
                self.t_run = now
                self.phase = 'running'
            elif now > self._deadline:
                raise DemoError(f'{self.law}: timed out after {self.o.start_timeout:g} s waiting for the first '
                                f'state; logs in {self.logs}\n' + self._all_logs())
        if self.phase == 'running':
            m = self.monitor
            if m.fault:
                raise DemoError(f'{self.law}: the plant faulted: {m.fault}; logs in {self.logs}')
            if m.sim_ns >= self.t_end:
                self.sim_wall = now - self.t_run
                self.phase = 'done'
            elif now - m.updated > self.o.stall_timeout:
                raise DemoError(f'{self.law}: simulated time stopped at {self.simulated:.3f} s for '
                                f'{self.o.stall_timeout:g} s; logs in {self.logs}\n' + self._all_logs())

    def stop(self):
        """Stop the processes, close the bag, close the monitor (once)."""
        if self._stopped:
            return
        self._stopped = True
        self.launch.stop()
        if self.recorder is not None:
            self.written = self.recorder.stop()
        if self.monitor is not None:
            self.monitor.close()

    def result(self) -> RunResult:
        notes = []
        for p in self.launch.processes:
            if p.failed and p.stopped_by_us:
                # the run is complete and the bag closed: a node that fails while stopping is
                # reported, not fatal (rclpy can raise from a wait interrupted by SIGINT)
                last = _tail(p.log_path, 1)
                notes.append(f'{p.name} {p.describe()} after the run (log: logs/{self.law}/'
                             f'{p.log_path.name}: {last.strip()[:160]})')
                self.demo.progress.say(f'  warning: {self.law}: {notes[-1]}')
            elif p.failed:
                raise DemoError(f'{self.law}: {p.name} {p.describe()}; logs in {self.logs}\n--- {p.name}:\n'
                                f'{_tail(p.log_path)}')
        return RunResult(law=self.law, bag=Path(self.written.path), t_start_ns=self.t0, t_end_ns=self.t_end,
                         wall_s=time.monotonic() - self.t_wall if self.t_wall else 0.0,
                         sim_s=self.sim_wall or float('nan'), messages=self.written.message_count,
                         kp=self.kp, kd=self.kd, logs=self.logs, notes=notes)
