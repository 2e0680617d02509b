// Frames in, commands executed, replies out: the link task and everything a host frame can
// ask for. Whether motion is allowed, and what a fault does, is policy (app.cpp).
#include <cmath>

#include "core/app/app.hpp"

namespace uavarm::app {

using proto::FaultBit;
using proto::Mode;
using proto::MsgId;
using proto::NackCode;

namespace {

constexpr size_t kRxBytesPerTick = 1024;  // bounds the time one tick spends decoding
// Minimum-jerk peak speed is 1.875 x the mean speed (see core/arm/quintic.hpp).
constexpr float kQuinticPeakToMean = 1.875f;

arm::IkBranch map_branch(proto::IkBranch b) {
    switch (b) {
        case proto::IkBranch::kPrimary: return arm::IkBranch::kPrimary;
        case proto::IkBranch::kSecondary: return arm::IkBranch::kMirrored;
        case proto::IkBranch::kNearest: break;
    }
    return arm::IkBranch::kNearest;
}

}  // namespace

void App::task_link(uint64_t now_us) {
    // On the real time since the last HEARTBEAT, before anything queued is taken: after a
    // stall longer than the timeout, a HEARTBEAT that waited in the link does not count.
    check_heartbeat(now_us);
    session_.receive(
        kRxBytesPerTick, now_us, [this](const proto::FrameView& f, uint64_t t) { on_frame(f, t); },
        [this](const proto::RejectInfo& r) { on_reject(r); });
    apply_params(now_us);
    if (board_.stop_button_pressed()) raise_fault(FaultBit::kStopButton, now_us);
}

void App::on_reject(const proto::RejectInfo& r) {
    // A frame whose CRC passed but whose id or length is wrong was meant for us: say so.
    if (!r.header_valid || !session_.open()) return;
    if (r.reason == proto::RejectReason::kUnknownId)
        session_.nack(r.seq, r.msg_id, NackCode::kUnknownMessage, 0);
    else if (r.reason == proto::RejectReason::kBadLength)
        session_.nack(r.seq, r.msg_id, NackCode::kBadLength, 0);
}

void App::on_frame(const proto::FrameView& f, uint64_t now_us) {
    const uint64_t t0 = clock_.now_us();
    Incoming in{f, now_us, 0};
    if (!proto::is_command(f.msg_id)) {
        // HELLO and HEARTBEAT (the decoder passes no other id of this direction): answered
        // by their own replies, never de-duplicated.
        dispatch(in);
    } else if (const proto::CommandOutcome* seen = session_.dedupe().find(f.seq, f.msg_id, f.crc)) {
        // A retransmission: same answer, no second execution. Before the session check, so
        // that a retry of a command that ran gets its answer after the session closed (its
        // heartbeat timeout) too; the record is the last session's only (Session::set_open).
        session_.count_duplicate();
        if (seen->nack_code == 0) session_.ack(f.seq, f.msg_id);
        else session_.nack(f.seq, f.msg_id, static_cast<NackCode>(seen->nack_code), seen->detail);
    } else if (!session_.open()) {
        // Not executed; the detail says whether it can have run before (kNoSessionNotRun).
        session_.nack(f.seq, f.msg_id, NackCode::kNoSession, session_.no_session_detail(f.seq));
    } else {
        const NackCode code = dispatch(in);
        session_.dedupe().record(f.seq, f.msg_id, f.crc,
                                 proto::CommandOutcome{static_cast<uint8_t>(code), in.detail});
        if (code == kAccepted) session_.ack(f.seq, f.msg_id);
        else session_.nack(f.seq, f.msg_id, code, in.detail);
        if (f.msg_id == static_cast<uint8_t>(MsgId::kEnterBootloader) && code == kAccepted) {
            board_.enter_bootloader();
        }
    }
    note_task_time(proto::Task::kDispatch, static_cast<uint32_t>(clock_.now_us() - t0));
}

NackCode App::dispatch(Incoming& in) {
    const proto::FrameView& f = in.frame;
    // The decoder checked the id and the length: the two refusals cannot happen here.
    return proto::dispatch(f.msg_id, f.body, f.body_len, *this, NackCode::kUnknownMessage,
                           NackCode::kBadLength, in);
}

NackCode App::on_hello(const proto::Hello& h, Incoming& in) {
    const uint64_t now_us = in.now_us;
    const bool match = h.host_schema_hash == proto::kSchemaHash;
    proto::HelloReply r;
    r.hello_seq = in.frame.seq;
    r.result = match ? proto::HelloResult::kOk : proto::HelloResult::kSchemaMismatch;
    r.schema_hash = proto::kSchemaHash;
    r.protocol_version = proto::kProtocolVersion;
    for (int i = 0; i < 3; ++i) r.fw_version[i] = kFwVersion[i];
    r.build_id = board_.build_id();
#if defined(UAVARM_TARGET_STM32)
    r.target = proto::Target::kBoard;
#else
    r.target = proto::Target::kNative;
#endif
    r.max_frame_bytes = static_cast<uint16_t>(proto::kMaxFrameBytes);
    const hal::BootInfo info = board_.boot_info();
    r.reset_cause = info.reset_cause;
    r.crash_pc = info.fault_pc;
    r.crash_lr = info.fault_lr;
    r.fw_time_us = static_cast<uint32_t>(clock_.now_us());
    session_.set_open(match);
    if (match) {
        last_heartbeat_us_ = now_us;
        // A new session ends a heartbeat-timeout fault; motion still needs a new command.
        faults_latched_ &= ~FaultBit::kHeartbeatTimeout;
        faults_active_ &= ~FaultBit::kHeartbeatTimeout;
        leave_fault_mode_if_clear();
    }
    session_.send(r);
    if (!match) log(proto::LogLevel::kError, "HELLO refused: schema hash differs", now_us);
    return kAccepted;
}

NackCode App::on_heartbeat(const proto::Heartbeat& h, Incoming& in) {
    const proto::FrameView& f = in.frame;
    if (!session_.open()) {
        session_.nack(f.seq, f.msg_id, NackCode::kNoSession, 0);
        return NackCode::kNoSession;
    }
    last_heartbeat_us_ = in.now_us;
    proto::TimeSync ts;
    ts.heartbeat_seq = f.seq;
    ts.host_time_us = h.host_time_us;
    ts.fw_rx_us = static_cast<uint32_t>(in.now_us);
    ts.fw_tx_us = static_cast<uint32_t>(clock_.now_us());
    session_.send(ts);
    return kAccepted;
}

NackCode App::on_set_joint_target(const proto::SetJointTarget& m, Incoming& in) {
    const uint64_t now_us = in.now_us;
    const int bad = proto::first_nonfinite_field(m);
    if (bad >= 0) {
        in.detail = static_cast<uint16_t>(bad);
        return NackCode::kNotFinite;
    }
    if (m.duration_s < 0.0f || m.max_speed_rad_s < 0.0f) return NackCode::kBadValue;
    const NackCode allowed = motion_allowed();
    if (allowed != kAccepted) return allowed;
    const arm::JointAngles target{m.joint_angle_rad[0], m.joint_angle_rad[1]};
    const arm::ArmParams& p = traj_.params();
    if (target.theta1_rad < p.joint1.min_rad || target.theta1_rad > p.joint1.max_rad) {
        in.detail = 0;
        return NackCode::kOverLimit;
    }
    if (target.theta2_rad < p.joint2.min_rad || target.theta2_rad > p.joint2.max_rad) {
        in.detail = 1;
        return NackCode::kOverLimit;
    }
    float min_duration = m.duration_s;
    if (m.max_speed_rad_s > 0.0f) {
        const arm::JointState now = traj_.sample(now_us);
        const float d1 = std::fabs(target.theta1_rad - now.theta_rad[0]);
        const float d2 = std::fabs(target.theta2_rad - now.theta_rad[1]);
        const float d = d1 > d2 ? d1 : d2;
        const float t = kQuinticPeakToMean * d / m.max_speed_rad_s;
        if (t > min_duration) min_duration = t;
    }
    const arm::PlanResult r = traj_.move_to_deferred(target, now_us, min_duration, kReplanLeadUs);
    if (r.status == arm::PlanStatus::kOutsideLimits) return NackCode::kOverLimit;
    if (r.status == arm::PlanStatus::kNotFinite) return NackCode::kNotFinite;
    if (r.status != arm::PlanStatus::kOk) return NackCode::kBusy;
    trajectory_id_++;
    mode_ = Mode::kMoving;
    return kAccepted;
}

NackCode App::on_set_cartesian_target(const proto::SetCartesianTarget& m, Incoming& in) {
    const uint64_t now_us = in.now_us;
    const int bad = proto::first_nonfinite_field(m);
    if (bad >= 0) {
        in.detail = static_cast<uint16_t>(bad);
        return NackCode::kNotFinite;
    }
    if (!proto::is_valid(m.ik_branch) || m.duration_s < 0.0f || m.max_speed_rad_s < 0.0f)
        return NackCode::kBadValue;
    const NackCode allowed = motion_allowed();
    if (allowed != kAccepted) return allowed;
    const arm::Vec3 point{m.point_m_m[0], m.point_m_m[1], m.point_m_m[2]};
    const arm::PlanResult r =
        traj_.move_to_point(point, map_branch(m.ik_branch), now_us, m.duration_s, false,
                            kReplanLeadUs);
    if (r.status == arm::PlanStatus::kUnreachable) return NackCode::kUnreachable;
    if (r.status == arm::PlanStatus::kOutsideLimits) return NackCode::kUnreachable;
    if (r.status == arm::PlanStatus::kNotFinite) return NackCode::kNotFinite;
    if (r.status != arm::PlanStatus::kOk) return NackCode::kBusy;
    trajectory_id_++;
    mode_ = Mode::kMoving;
    return kAccepted;
}

NackCode App::on_stop(const proto::Stop& m, Incoming& in) {
    const uint64_t now_us = in.now_us;
    if (!proto::is_valid(m.kind)) return NackCode::kBadValue;
    if (m.kind == proto::StopKind::kFreeze && est_[0].valid() && est_[1].valid()) {
        traj_.reset(arm::JointAngles{est_[0].angle_rad(), est_[1].angle_rad()}, now_us);
        standing_.reset();  // the plan now holds the arm where it hangs
    } else {
        traj_.stop_deferred(now_us, kReplanLeadUs);
    }
    trajectory_id_++;
    if (mode_ == Mode::kMoving) mode_ = Mode::kHold;
    return kAccepted;
}

NackCode App::on_torque(const proto::Torque& m, Incoming& in) {
    const uint64_t now_us = in.now_us;
    if (m.enable > 1) return NackCode::kBadValue;
    // The host decides from now on: no torque comes back by itself.
    restore_torque_ = false;
    torque_lost_to_fault_ = false;
    if (m.enable == 0) {
        set_torque(false);
        if (mode_ == Mode::kHold || mode_ == Mode::kMoving) mode_ = Mode::kIdle;
        return kAccepted;
    }
    if ((faults_latched_ & kSevereFaults) != 0) return NackCode::kWrongMode;
    if (mode_ == Mode::kBoot || !est_[0].valid() || !est_[1].valid())
        return NackCode::kServoFault;
    if (!hold_present_pose(now_us)) return NackCode::kServoFault;
    mode_ = Mode::kHold;
    return kAccepted;
}

NackCode App::on_set_param(const proto::SetParam& m, Incoming& in) {
    in.detail = m.param_id;
    const int index = ParamTable::index_of(m.param_id);
    if (index < 0) return NackCode::kUnknownParam;
    if (mode_ == Mode::kMoving) return NackCode::kBusy;
    const bool torque_off_only =
        ParamTable::info(static_cast<size_t>(index)).policy == proto::ParamPolicy::kTorqueOffOnly;
    if (torque_off_only && (torque_wanted_ || servos_.torque_on())) return NackCode::kWrongMode;
    const NackCode code = params_.set(m.param_id, m.value);
    if (code != kAccepted) return code;
    send_param_value(in.frame.seq, static_cast<size_t>(index));
    return kAccepted;
}

void App::send_param_value(uint16_t seq, size_t index) {
    proto::ParamValue v;
    v.request_seq = seq;
    v.param_id = ParamTable::info(index).id;
    v.value = params_.value_at(index);
    v.index = static_cast<uint16_t>(index);
    v.param_count = static_cast<uint16_t>(proto::kParamCount);
    session_.send(v);
}

NackCode App::on_get_param(const proto::GetParam& m, Incoming& in) {
    const uint16_t seq = in.frame.seq;
    in.detail = m.param_id;
    if (m.param_id == proto::kParamIdAll) {
        const size_t frame = proto::wire_bytes_max(proto::ParamValue::kBodyBytes) + 1;  // + 0x00
        // Whole answer or none: the ACK/NACK must follow every PARAM_VALUE.
        if (board_.host_link().write_space() < (proto::kParamCount + 1) * frame)
            return NackCode::kBusy;
        for (size_t i = 0; i < proto::kParamCount; ++i) send_param_value(seq, i);
        return kAccepted;
    }
    const int index = ParamTable::index_of(m.param_id);
    if (index < 0) return NackCode::kUnknownParam;
    send_param_value(seq, static_cast<size_t>(index));
    return kAccepted;
}

NackCode App::on_params_store(const proto::ParamsStore& m, Incoming& in) {
    const uint64_t now_us = in.now_us;
    if (!proto::is_valid(m.action)) return NackCode::kBadValue;
    if (mode_ == Mode::kMoving) return NackCode::kBusy;
    if (m.action == proto::ParamStoreAction::kSave) {
        if (params_.save(board_.param_store()) != hal::StoreStatus::kOk) {
            raise_fault(FaultBit::kParamStoreFailed, now_us);
            return NackCode::kStoreFailed;
        }
        return kAccepted;
    }
    // Geometry may change under the arm.
    if (torque_wanted_ || servos_.torque_on()) return NackCode::kWrongMode;
    if (m.action == proto::ParamStoreAction::kLoad) {
        const hal::StoreStatus st = params_.load(board_.param_store());
        note_params_loaded(st, now_us);
        // Refused values were replaced by defaults (and reported): the load itself happened.
        return st == hal::StoreStatus::kCorrupt ? NackCode::kStoreFailed : kAccepted;
    }
    params_.set_defaults();
    return kAccepted;
}

NackCode App::on_clear_faults(const proto::ClearFaults& m, Incoming& in) {
    const uint64_t now_us = in.now_us;
    const bool hold = params_.app().boot_torque == proto::BootTorque::kHold;
    const bool reboot = (m.mask & faults_latched_ & kServoFaults) != 0;
    if (reboot) {
        // The servos boot again (overloaded ones are rebooted): the manager forgets the
        // torque it had commanded, so the torque is back only by the restart policy.
        if (torque_wanted_) torque_lost_to_fault_ = true;
        servos_.clear_faults(now_us);
        torque_wanted_ = false;
        if (!hold) servos_.set_torque(false);
    }
    faults_latched_ &= ~m.mask;
    faults_active_ &= ~(m.mask & kEventFaults);  // the others follow their checks
    const bool clear = (faults_latched_ & kSevereFaults) == 0;
    if (reboot && clear) {
        mode_ = Mode::kBoot;
        restore_torque_ = hold && torque_lost_to_fault_;
        torque_lost_to_fault_ = false;
        return kAccepted;
    }
    leave_fault_mode_if_clear();
    if (clear && torque_lost_to_fault_) {
        torque_lost_to_fault_ = false;
        // The fault policy took the torque (TORQUE_OFF): hold where the arm hangs now.
        if (hold && hold_present_pose(now_us)) mode_ = Mode::kHold;
    }
    return kAccepted;
}

NackCode App::on_enter_bootloader(const proto::EnterBootloader& m, Incoming&) {
    if (m.magic != proto::kBootloaderMagic) return NackCode::kBadValue;
    set_torque(false);  // on_frame hands over to the board after the ACK
    return kAccepted;
}

}  // namespace uavarm::app
