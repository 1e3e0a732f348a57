"""A short soak (issue 16): the real-time loop (simulated_plant at 1 kHz, UR5e, computed torque,
the tour looping) and the recorder as four processes for 60 s, sampled every 10 s
(robot_dynamics.apps.soak; the 10-minute run is bench/bench_soak.py, `make bench`).

Asserted: every process alive at every sample and at the end, no plant fault, every
joint_states / effort_commands value in the bag finite, no message lost on the reliable topics
(publisher sequence numbers without a gap; publisher depth 1000, recorder depth 1000), and the
RSS of each process grew less than 5 MB between the 20 s and the 60 s sample.

Why 5 MB over 40 s means something: the loop moves 1000 states a second (the plant publishes
each, the controller takes each and publishes two messages, the recorder takes three), so
anything kept per cycle -- one Python float is 24 B, a list of six 56 + 6 x 32 B, a message
object several hundred -- grows a process by at least 125 B x 1000/s x 40 s = 5 MB (the recorder
by 3 x that per kept item). After 20 s the allocator has warmed up: in the runs here no process
grew more than 1.7 MB from its 10 s sample on (the recorder; the nodes < 0.7 MB in 10 minutes).
No timing is asserted: the on-time share, jitter and compute times are printed (the shared VM's,
not the code's)."""
from robot_dynamics.apps import soak

GROWTH_FROM, MAX_GROWTH = 20.0, 5 * 2**20


def test_short_soak_keeps_memory_flat_and_loses_nothing(tmp_path):
    r = soak.run_soak(duration=60.0, interval=10.0, out_dir=tmp_path, keep_bag=False, log=lambda line: None)
    report = soak.table(r, GROWTH_FROM)
    print('\n' + report)
    assert all(all(s['alive'].values()) for s in r['samples']), report
    assert all(r['alive_at_end'].values()), (r['alive_at_end'], r['exit_codes'])
    assert r['samples'][-1]['t'] >= 60.0 and len(r['samples']) == 7
    assert not r['plant_faults'] and not r['plant_fault_logged'], r['plant_faults']
    assert r['plant_diagnostics'] > 0 and r['controller_diagnostics'] > 0, report
    counts = r['bag']['counts']
    # the loop ran (states and commands in the bag: at least a tenth of real time even on a loaded VM)
    assert counts['/joint_states'] > 6000 and counts['/effort_commands'] > 6000, counts
    assert r['bag']['nonfinite'] == {'/joint_states': 0, '/effort_commands': 0}
    for topic, x in r['bag']['losses'].items():
        assert x['lost'] == 0 and x['duplicates'] == 0, (topic, x)
    assert set(r['bag']['losses']) == set(soak.SINGLE_PUBLISHER)
    for name in soak.PROCESSES:
        assert soak.rss_growth(r['samples'], name, GROWTH_FROM) < MAX_GROWTH, report
