r"""``analyze_bag(path, model=None, out_dir=None) -> Summary``: the figures of a recorded run.

What is computed (per joint and overall; formulas in :mod:`robot_dynamics.analysis.metrics`):

* tracking error e = q_d − q (RMS, max, final), with q_d from ``controller_state`` (else ``setpoint``);
* task-space tracking (with ``pose_setpoint`` and a model): the tool pose error
  e_x = [p_d − p; log(R_d Rᵀ)] of the controller (:func:`robot_dynamics.model.poses.pose_error`)
  at every state, T = the model's pose of the tool frame at q, T_d = the pose setpoint in force;
  RMS, max and final of ‖p_d − p‖ (m) and of the rotation angle ‖log(R_d Rᵀ)‖ (rad);
* step responses where the reference jumps (rise time 10–90 %, overshoot, 2 % settling time);
* torque peak and RMS, applied (``joint_states.effort``) and commanded (``controller_state.effort``);
  saturation share (the controller's ``saturation`` term non-zero; without terms: |τ| at the
  model's effort limit);
* controller latency: receive time of ``controller_state`` minus the stamp of the state it answers
  when the stamps run on the recorder's clock; otherwise (simulated-time stamps) the send time
  (``publish_time``, the publisher's source timestamp) of ``controller_state`` minus that of the
  state, or, in a bag without send times, the difference of the two receive times
  (``latency.method`` says which). p50, p99, max;
* loop period and jitter of ``joint_states`` (stamps and receive times), ``controller_state`` and
  ``effort_commands`` (receive times); states left unanswered;
* mechanical power τ q̇ and energy ∫ τ q̇ dt (applied torque);
* model residual r = τ_applied − ID(q, q̇, q̈) with q̈ from a Savitzky–Golay derivative of q̇;
  the applied torque is matched to the state it acted on: the lag (in samples) that best lines
  ``joint_states.effort`` up with the commands (the simulated plant publishes with state k the
  torque applied from k−1 to k: lag 1) unless ``effort_lag`` is given. Also the fitted mass
  scale: the arm behaves like the model with masses × s.

The model (for the residual and the effort limits): the ``model`` argument (a RobotModel, or a
source for ``load_model``), else the ``robot_dynamics`` metadata record of the bag (written by
``robot-dynamics record --model``: the source, its joints, and the model file's text).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from robot_dynamics.analysis import metrics
from robot_dynamics.analysis.report import write_report
from robot_dynamics.analysis.run import RunSeries, held_index, load_run
from robot_dynamics.analysis.summary import Summary, clean

DEFAULT_STEP_THRESHOLD = 0.01     # rad (m) per sample
DEFAULT_QDD_WINDOW = 11           # samples
MAX_EFFORT_LAG = 3
BLOCK = 32768                     # rows per block of the residual computation


def _per_joint(joints, values):
    return {j: v for j, v in zip(joints, np.asarray(values, float).tolist())}


# --- the model ------------------------------------------------------------------------------------

def resolve_model(model, bag):
    """(RobotModel or None, description). ``model``: a RobotModel, a load_model source, or None
    (then the bag's ``robot_dynamics`` record)."""
    from robot_dynamics import RobotModel, load_model
    if isinstance(model, RobotModel):
        return model, {'name': model.name, 'source': str(model.source), 'from': 'argument'}
    if model:
        m = load_model(model)
        return m, {'name': m.name, 'source': str(model), 'from': 'argument'}
    rec = bag.metadata_record('robot_dynamics')
    if not rec or not rec.get('model'):
        return None, None
    joints = json.loads(rec.get('model_joints') or '[]') or None
    src, text = rec['model'], rec.get('model_text')
    if text:     # the model file as it was when the run was recorded
        from robot_dynamics.yaml_io import load_yaml_text
        if rec.get('model_format') == 'dh_yaml':
            text = load_yaml_text(text, f'{bag.path}: model text in the robot_dynamics metadata record')
        m = load_model(text, joints=joints)
        return m, {'name': m.name, 'source': src, 'from': 'bag (model file text stored at recording)'}
    try:
        m = load_model(src, joints=joints)
    except Exception as exc:
        from robot_dynamics.exceptions import ModelLoadError
        raise ModelLoadError(f'the bag names the model {src!r}, which cannot be loaded here ({exc}); '
                             f'pass the model with --model') from exc
    return m, {'name': m.name, 'source': src, 'from': 'bag'}


def fit_model_joints(model, joints):
    """A URDF model loaded with all its movable joints (Panda's fingers...) is reloaded with only
    the joints the run has, the others locked; otherwise the model must cover the run's joints."""
    if model is None or set(model.joint_names) == set(joints):
        return model
    missing = [j for j in joints if j not in model.joint_names]
    if not missing and model.urdf_xml is not None:
        from robot_dynamics import load_model
        m = load_model(model.urdf_xml, joints=[j for j in model.joint_names if j in joints])
        m.gravity = model.gravity
        return m
    if missing or len(model.joint_names) != len(joints):
        from robot_dynamics.exceptions import JointMismatch
        raise JointMismatch(f'the model {model.name} has joints {", ".join(model.joint_names)}; the run has '
                            f'{", ".join(joints)}: pick the model of this run (--model)')
    return model


# --- the figures ----------------------------------------------------------------------------------

def effort_lag(series: RunSeries, max_lag: int = MAX_EFFORT_LAG):
    """The lag L (samples) for which joint_states.effort[k + L] best equals the commanded torque
    answering state k (median |difference|); None if either is missing."""
    tau, cmd = series.tau, series.tau_cmd
    if np.isnan(tau).all() or np.isnan(cmd).all():
        return None, None
    if tau.shape[0] > 60000:        # a few evenly spread stretches are plenty to see the lag
        idx = (np.arange(0, tau.shape[0] - max_lag, tau.shape[0] // 20000))
        pairs = [(tau[idx + L], cmd[idx]) for L in range(max_lag + 1)]
    else:
        pairs = [(tau[L:] if L else tau, cmd[:cmd.shape[0] - L] if L else cmd) for L in range(max_lag + 1)]
    best = None
    for L, (a, b) in enumerate(pairs):
        d = np.abs(a - b)
        d = d[np.isfinite(d)]
        if d.size == 0:
            continue
        med = float(np.median(d))
        if best is None or med < best[1] - 1e-12:
            best = (L, med)
    return best if best else (None, None)


def _quoted(names) -> str:
    return ', '.join(f'"{n}"' for n in names)


def pose_targets(series: RunSeries, model):
    """((M, 4, 4) the pose_setpoint messages as base-frame poses, NaN where refused; (M,) bool
    kept; notes). A pose is taken as the controller's ``on_pose`` takes it: its frame_id ``''`` or a
    frame fixed to the base (converted into the base frame with the model), a finite position and a
    quaternion of norm within QUATERNION_TOLERANCE of 1 (normalised); the others are refused (the
    controller keeps the pose it had)."""
    import pinocchio as pin

    from robot_dynamics.bounds import QUATERNION_TOLERANCE
    from robot_dynamics.model.poses import base_frames
    p = series.pose_setpoint
    M = len(p.frame_id)
    _axes, placements = base_frames(model)
    T_msg = np.full((M, 4, 4), np.nan)
    keep = np.zeros(M, bool)
    unknown, bad, converted = {}, 0, {}
    for i, frame in enumerate(p.frame_id):
        T_frame = placements.get(frame)
        if T_frame is None:
            unknown[frame] = unknown.get(frame, 0) + 1
            continue
        pos, quat = p.position[i], p.orientation[i]
        norm = float(np.sqrt(quat @ quat))
        if not (np.isfinite(pos).all() and np.isfinite(quat).all()) or abs(norm - 1.0) > QUATERNION_TOLERANCE:
            bad += 1
            continue
        x, y, z, w = (quat / norm).tolist()
        T = np.eye(4)
        T[:3, :3] = pin.Quaternion(w, x, y, z).toRotationMatrix()
        T[:3, 3] = pos
        if T_frame is not True:
            T = T_frame @ T
            converted[frame] = converted.get(frame, 0) + 1
        T_msg[i] = T
        keep[i] = True
    notes = []
    if unknown:
        notes.append(f'{sum(unknown.values())} pose_setpoint message(s) in frame(s) {_quoted(sorted(unknown))}, '
                     f'not the base frame or a frame fixed to it in {model.name}: skipped (the controller '
                     f'refuses them and keeps the pose it had)')
    if bad:
        notes.append(f'{bad} pose_setpoint message(s) with a non-finite value or a quaternion of norm not 1 '
                     f'(within {QUATERNION_TOLERANCE:g}): skipped (the controller refuses them)')
    if converted:
        notes.append(f'{sum(converted.values())} pose_setpoint message(s) in frame(s) '
                     f'{_quoted(sorted(converted))} (fixed to the base): converted into the base frame')
    return T_msg, keep, notes


def task_tracking(series: RunSeries, model, tool_frame=None):
    """(figures or None, (N, 6) pose error e_x = [p_d − p; log(R_d Rᵀ)] (NaN where no pose is in
    force) or None, notes) of the tool frame (``tool_frame``, default the model's) against the
    pose_setpoint in force at each state."""
    from robot_dynamics.exceptions import UnknownLink
    from robot_dynamics.model.poses import pose_error
    p = series.pose_setpoint
    if model is not None:
        frame = tool_frame or model.tool_frame
        try:
            model.frame_id(frame)
        except UnknownLink:
            raise UnknownLink(f'tool frame (--tool-frame) {frame!r} is not a frame of the model {model.name}; '
                              f'its frames: {", ".join(model.frame_names)}') from None
    if p is None:
        return None, None, []
    if model is None:
        return None, None, [f'pose_setpoint recorded ({len(p.frame_id)} messages) but no model (pass --model, '
                            f'or record with --model): no task-space tracking figures']
    T_msg, keep, notes = pose_targets(series, model)
    idx = held_index(series, keep)
    where = {j: i for i, j in enumerate(series.joints)}
    q = series.q[:, [where[j] for j in model.joint_names]]
    rows = np.flatnonzero((idx >= 0) & np.isfinite(q).all(axis=1))
    N = series.t.size
    err = np.full((N, 6), np.nan)
    for k in rows.tolist():
        err[k] = pose_error(T_msg[idx[k]], model.link_pose(q[k], frame))
    before = int((idx < 0).sum())
    if before:
        notes.append(f'{before} of {N} states have no pose_setpoint in force (before the first one): no task '
                     f'error there')
    if rows.size == 0:
        notes.append('no state has a pose_setpoint in force: no task-space tracking figures')
        return None, None, notes
    pos = np.linalg.norm(err[rows, :3], axis=1)
    ang = np.linalg.norm(err[rows, 3:], axis=1)
    fig = {'reference': p.source, 'tool_frame': frame, 'messages': len(p.frame_id),
           'messages_used': int(keep.sum()), 'samples': int(rows.size),
           'position_rms_m': float(np.sqrt(np.mean(pos ** 2))), 'position_max_m': float(pos.max()),
           'position_final_m': float(pos[-1]),
           'orientation_rms_rad': float(np.sqrt(np.mean(ang ** 2))), 'orientation_max_rad': float(ang.max()),
           'orientation_final_rad': float(ang[-1])}
    return fig, err, notes


def analyze_run(series: RunSeries, model=None, *, step_threshold=DEFAULT_STEP_THRESHOLD,
                qdd_window=DEFAULT_QDD_WINDOW, effort_lag_samples=None, stage=None, tool_frame=None):
    """(figures, derived arrays) of an aligned run; ``model`` (RobotModel or None) for the
    residual, the effort limits and the task-space error (of ``tool_frame``, default the model's);
    ``stage``: an optional callable(message) told of the residual."""
    J = series.joints
    t = series.t
    notes = list(series.notes)
    fig = {'samples': int(t.size), 'joints': list(J),
           'duration_s': float(t[-1] - t[0]) if t.size > 1 else 0.0,
           'reference': series.reference_source}
    derived = {}
    # tracking
    if series.joint_reference:
        tr = metrics.tracking_error(series.q, series.q_d)
        fig['tracking'] = {'rms': _per_joint(J, tr['rms']), 'max': _per_joint(J, tr['max']),
                           'final': _per_joint(J, tr['final']), 'overall_rms': tr['overall_rms'],
                           'overall_max': tr['overall_max'], 'overall_final': tr['overall_final'],
                           'samples': tr['samples']}
        derived['error'] = series.q_d - series.q
        steps = []
        for j, k, end in metrics.detect_steps(series.q_d, step_threshold):
            sr = metrics.step_response(t, series.q, series.q_d, j, k, end).to_dict()
            sr['joint'] = J[j]
            steps.append(sr)
        fig['steps'] = steps
    else:
        fig['tracking'] = None
        fig['steps'] = []
    fig['task_tracking'], task_err, task_notes = task_tracking(series, model, tool_frame)
    notes += task_notes
    if task_err is not None:
        derived['task_error'] = task_err
    # torques
    applied = metrics.torque_stats(series.tau)
    commanded = metrics.torque_stats(series.tau_cmd)
    fig['torque'] = {
        'applied': {'peak': _per_joint(J, applied['peak']), 'rms': _per_joint(J, applied['rms']),
                    'samples': applied['samples']},
        'commanded': {'peak': _per_joint(J, commanded['peak']), 'rms': _per_joint(J, commanded['rms']),
                      'samples': commanded['samples']}}
    # saturation
    sat_mask = None
    if 'saturation' in series.terms:
        answered = np.isfinite(series.terms['saturation']).all(axis=1)
        sat_mask = metrics.saturation_from_terms(series.terms['saturation'], series.tau_cmd)[answered]
        method = 'controller_terms saturation term non-zero'
    elif model is not None and np.isfinite(model.limits.effort).any():
        tau = series.tau_cmd if not np.isnan(series.tau_cmd).all() else series.tau
        ok = np.isfinite(tau).all(axis=1)
        lim = _model_order(model, J, model.limits.effort)
        sat_mask = metrics.saturation_from_limits(tau[ok], lim)
        method = "|tau| at the model's effort limit"
    if sat_mask is not None and sat_mask.shape[0]:
        share = metrics.saturation_share(sat_mask)
        fig['saturation'] = {'method': method, 'per_joint': _per_joint(J, share['per_joint']),
                             'any': share['any'], 'samples': int(sat_mask.shape[0])}
    else:
        fig['saturation'] = None
    # latency
    fig['latency'], derived['latency_s'] = _latency(series)
    # loop
    fig['loop'] = _loop(series)
    # power
    lag_info = effort_lag(series) if effort_lag_samples is None else (int(effort_lag_samples), None)
    lag = lag_info[0] or 0
    tau_app = metrics.shifted(series.tau, lag)
    if not np.isnan(series.qd).all() and not np.isnan(tau_app).all():
        pe = metrics.power_energy(t, tau_app, series.qd)
        fig['power'] = {'energy_J': _per_joint(J, pe['energy']), 'positive_work_J': _per_joint(J, pe['positive_work']),
                        'total_energy_J': pe['total_energy'], 'total_positive_work_J': pe['total_positive_work'],
                        'peak_total_power_W': pe['peak_total_power']}
        derived['power'] = np.asarray(tau_app) * series.qd
    else:
        fig['power'] = None
    # residual
    fig['residual'] = None
    derived['effort_lag'] = lag
    if model is None:
        notes.append('no model (pass --model, or record with --model): no model residual')
    elif np.isnan(series.qd).all() or np.isnan(series.tau).all():
        notes.append('joint_states lack velocities or efforts: no model residual')
    else:
        if stage:
            stage(f'model residual: inverse dynamics of {model.name} at {series.t.size} states')
        t0 = time.perf_counter()
        res, arrays = model_residual(series, model, qdd_window=qdd_window, lag=lag)
        res['seconds'] = time.perf_counter() - t0
        res['effort_lag'] = lag
        res['effort_lag_method'] = ('given' if effort_lag_samples is not None else
                                    f'best match of joint_states.effort with controller_state.effort '
                                    f'(median |difference| {lag_info[1]:.3g} N m)' if lag_info[1] is not None
                                    else 'no commands to match: 0')
        fig['residual'] = res
        derived.update(arrays)
    fig['notes'] = notes
    return fig, derived


def _model_order(model, joints, values):
    where = {j: i for i, j in enumerate(model.joint_names)}
    v = np.asarray(values, float)
    return np.array([v[where[j]] if j in where else np.inf for j in joints])


def _latency(series: RunSeries):
    answered = series.cs_log_ns >= 0
    if not answered.any():
        return None, None
    cs_log = series.cs_log_ns[answered]
    stamps = series.stamp_ns[answered]
    offset = np.median(np.abs(series.js_log_ns - series.stamp_ns))
    if offset < 10e9:     # the stamps run on the recorder's clock (wall time, or sim time for both)
        lat = (cs_log - stamps) / 1e9
        method = 'receive time of controller_state - stamp of the state it answers'
    elif _has_send_times(series, answered):
        # both send times are taken by the publishers on this machine's clock, so an answer is never
        # sent before its state; the recorder's receive times are not ordered that way (it may get the
        # answer before the state when the state's delivery to it is late)
        lat = (series.cs_pub_ns[answered] - series.js_pub_ns[answered]) / 1e9
        method = ('send time of controller_state - send time of the state it answers (the publishers\' '
                  'source timestamps; the stamps are simulated time, not the recorder\'s clock)')
    else:
        lat = (cs_log - series.js_log_ns[answered]) / 1e9
        method = ('receive time of controller_state - receive time of the state it answers (the stamps '
                  'are simulated time, not the recorder\'s clock)')
    d = metrics.distribution(lat)
    fig = {'method': method, 'count': d['count'], 'p50_ms': d['p50'] * 1e3, 'p99_ms': d['p99'] * 1e3,
           'max_ms': d['max'] * 1e3, 'mean_ms': d['mean'] * 1e3, 'min_ms': d['min'] * 1e3}
    full = np.full(series.t.size, np.nan)
    full[answered] = lat
    return fig, full


def _has_send_times(series: RunSeries, answered) -> bool:
    """The bag has real send times (publish_time) for the states and their answers: set, and not
    merely the receive times again (a recorder without source timestamps writes those)."""
    js, cs = series.js_pub_ns, series.cs_pub_ns
    if js is None or cs is None:
        return False
    js, cs = js[answered], cs[answered]
    if (js <= 0).any() or (cs <= 0).any():
        return False
    return not (np.array_equal(js, series.js_log_ns[answered]) and np.array_equal(cs, series.cs_log_ns[answered]))


def _loop(series: RunSeries) -> dict:
    def ms(p):
        return {k: (v * 1e3 if k in ('median', 'mean', 'jitter_std', 'jitter_p99', 'max') else v)
                for k, v in p.items()}
    out = {'joint_states_stamps': ms(metrics.period_stats(series.stamp_ns)),
           'joint_states_received': ms(metrics.period_stats(series.js_log_ns))}
    for topic in ('/controller_state', '/effort_commands'):
        if topic in series.topic_log_ns:
            out[topic.strip('/') + '_received'] = ms(metrics.period_stats(series.topic_log_ns[topic]))
    out['unanswered_states'] = int((series.cs_log_ns < 0).sum()) if series.reference_source == 'controller_state' \
        else None
    return out


def model_residual(series: RunSeries, model, *, qdd_window=DEFAULT_QDD_WINDOW, lag=0):
    """Residual figures and arrays: r = τ_applied − ID(q, q̇, q̈), per joint in series order.
    Computed in blocks of BLOCK rows (inverse dynamics, model torque, residual and the sums of
    the statistics while a block is in the cache)."""
    from robot_dynamics.analysis.dynamics import InverseDynamicsBatch
    J = series.joints
    where = {j: i for i, j in enumerate(J)}
    missing = [j for j in model.joint_names if j not in where]
    if missing:
        from robot_dynamics.exceptions import JointMismatch
        raise JointMismatch(f'the model {model.name} has joint(s) {", ".join(missing)} that joint_states '
                            f'lacks (it has {", ".join(J)})')
    cols = np.array([where[j] for j in model.joint_names])
    same = np.array_equal(cols, np.arange(len(J)))
    qdd, method = metrics.acceleration(series.t, series.qd, window=qdd_window)
    q, qd, a = (series.q, series.qd, qdd) if same else (series.q[:, cols], series.qd[:, cols], qdd[:, cols])
    tau_all = series.tau if same else series.tau[:, cols]
    N, n = q.shape
    ident = InverseDynamicsBatch(model)
    r = np.empty((N, n))
    acc = metrics.ResidualStats(n, rows=N)
    id_seconds = 0.0
    for start in range(0, N, BLOCK):
        sl = slice(start, min(N, start + BLOCK))
        qb, qdb, ab = q[sl], qd[sl], a[sl]
        tb = tau_all[start + lag:sl.stop + lag]          # the torque that acted on these states
        if tb.shape[0] < qb.shape[0]:                   # past the last sample: none
            tb = np.vstack([tb, np.full((qb.shape[0] - tb.shape[0], n), np.nan)])
        ok = np.isfinite(qb).all(1) & np.isfinite(qdb).all(1) & np.isfinite(ab).all(1)
        t0 = time.perf_counter()
        if ok.all():
            rigid, friction = ident(qb, qdb, ab)
        else:
            rigid = np.full(qb.shape, np.nan)
            friction = np.full(qb.shape, np.nan)
            if ok.any():
                rigid[ok], friction[ok] = ident(qb[ok], qdb[ok], ab[ok])
        id_seconds += time.perf_counter() - t0
        rigid += friction                    # in place: the model torque
        np.subtract(tb, rigid, out=r[sl])
        acc.add(r[sl], tb, rigid, friction)
    stats = acc.result()
    samples = int(np.isfinite(q).all(1).sum())
    names = model.joint_names
    fig = {'qdd_method': method, 'rms': _per_joint(names, stats['rms']), 'mean': _per_joint(names, stats['mean']),
           'max': _per_joint(names, stats['max']), 'median_abs': _per_joint(names, stats['median_abs']),
           'relative_rms': _per_joint(names, stats['relative_rms']),
           'overall_rms': stats['overall_rms'], 'overall_relative_rms': stats['overall_relative_rms'],
           'mass_scale': stats['mass_scale'], 'samples': stats['samples'],
           'inverse_dynamics_seconds': id_seconds,
           'inverse_dynamics_rate': samples / id_seconds if id_seconds > 0 else None}
    back = np.argsort(cols)

    def full(x):             # back to the series' joint order (the model's order when it covers fewer)
        return x if same or len(cols) != len(J) else x[:, back]
    return fig, {'qdd': qdd, 'residual': full(r), 'residual_joints': list(names)}


# --- entry point ----------------------------------------------------------------------------------

def analyze_bag(path, model=None, out_dir=None, *, step_threshold=DEFAULT_STEP_THRESHOLD,
                qdd_window=DEFAULT_QDD_WINDOW, effort_lag=None, plots=True, csv_rows=20000,
                progress=None, label=None, stage=None, tool_frame=None) -> Summary:
    """Analyse a bag folder or .mcap file; write the report to ``out_dir`` if given.

    Args:
        model: RobotModel or load_model source; default: the bag's ``robot_dynamics`` record.
        step_threshold: a reference jump of at least this much in one sample is a step (rad, m).
        qdd_window: Savitzky–Golay window for q̈ (samples, odd).
        effort_lag: samples by which joint_states.effort trails the state it acted on (default:
            found from the commands).
        plots: write PNG plots; csv_rows: at most this many rows in ``series.csv`` (every k-th
            sample; 0: all).
        progress: callback(done, total) while reading.
        stage: callable(message), called as each phase starts (read, figures, residual, plots,
            report); the command line prints these on stderr.
        tool_frame: the frame whose pose the task-space figures compare with ``pose_setpoint``
            (default: the model's tool frame; the torque_controller's ``tool_frame`` parameter).
    Raises:
        NotABagError, MissingTopicsError, BagError: naming what was found and what is missing.
    """
    from robot_dynamics.bag.reader import open_bag
    say = stage or (lambda message: None)
    timing = {}
    t0 = time.perf_counter()
    say(f'reading {path}')
    with open_bag(path) as bag:
        m, model_info = resolve_model(model, bag)
        series = load_run(bag, progress=progress)
        m = fit_model_joints(m, series.joints)
        bag_info = {'path': str(bag.path), 'closed': bag.closed, 'problems': list(bag.problems),
                    'duration_s': bag.duration_s, 'message_count': bag.message_count,
                    'topics': {t.name: {'type': t.type, 'count': t.message_count} for t in bag.topics.values()}}
    timing['read_s'] = time.perf_counter() - t0
    t1 = time.perf_counter()
    say(f'figures: {series.t.size} states of {len(series.joints)} joint(s)')
    fig, derived = analyze_run(series, m, step_threshold=step_threshold, qdd_window=qdd_window,
                               effort_lag_samples=effort_lag, stage=say, tool_frame=tool_frame)
    timing['metrics_s'] = time.perf_counter() - t1
    if not bag_info['closed']:
        fig['notes'].insert(0, 'the bag was not closed: ' + '; '.join(bag_info['problems']))
    fig = {'bag': bag_info, 'model': model_info, **fig, 'timing': timing}
    summary = Summary(clean(fig), series, derived, m, label=label or Path(str(path)).name)
    if out_dir is not None:
        t2 = time.perf_counter()
        write_report(summary, out_dir, plots=plots, csv_rows=csv_rows, stage=say)
        summary.figures['timing']['report_s'] = time.perf_counter() - t2
        (Path(out_dir) / 'summary.json').write_text(summary.to_json() + '\n', encoding='utf-8')
    summary.figures['timing']['total_s'] = time.perf_counter() - t0
    if out_dir is not None:
        (Path(out_dir) / 'summary.json').write_text(summary.to_json() + '\n', encoding='utf-8')
    return summary
