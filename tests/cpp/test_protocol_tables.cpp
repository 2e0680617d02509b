// Generated tables of uavarm_protocol.hpp: ids, lengths, parameters, enums, finiteness,
// offsets, structs and the command dispatch.
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>

#include "testing.hpp"
#include "uavarm_protocol.hpp"
#include "uavarm_protocol_vectors.inc"

using namespace uavarm::proto;

TEST_CASE("tables: message table is consistent with the structs") {
    CHECK(find_message(static_cast<uint8_t>(MsgId::kHello))->body_bytes == Hello::kBodyBytes);
    CHECK(find_message(static_cast<uint8_t>(MsgId::kWrenchPreview))->body_bytes ==
          WrenchPreview::kBodyBytes);
    CHECK(find_message(0x00) == nullptr);
    CHECK(find_message(0xFF) == nullptr);
    for (size_t i = 0; i < kMessageCount; ++i) {
        const MessageInfo& m = kMessages[i];
        CHECK(m.body_bytes <= kMaxBodyBytes);
        CHECK((m.direction == Direction::kHostToFw) == (m.id < 0x80));
        CHECK(find_message(m.id) == &m);
    }
    // The handshake's frozen layout: HELLO 0x01 and HELLO_REPLY 0x81.
    CHECK(static_cast<uint8_t>(Hello::kId) == 0x01);
    CHECK(static_cast<uint8_t>(HelloReply::kId) == 0x81);
    CHECK(kMaxWireBytes <= 512u);
    CHECK(kMaxFrameBytes == kHeaderBytes + kMaxBodyBytes + kCrcBytes);
}

TEST_CASE("tables: parameter defaults lie within their limits and match the arm config") {
    for (size_t i = 0; i < kParamCount; ++i) {
        const ParamInfo& p = kParams[i];
        CHECK(p.min_value <= p.default_value);
        CHECK(p.default_value <= p.max_value);
        CHECK(find_param_index(p.id) == static_cast<int>(i));
    }
    CHECK(find_param_index(kParamIdAll) == -1);
    const ParamInfo& l2 = kParams[find_param_index(static_cast<uint16_t>(ParamId::kL2M))];
    CHECK_NEAR(l2.default_value, 0.25f, 1e-7);
    const ParamInfo& hb =
        kParams[find_param_index(static_cast<uint16_t>(ParamId::kHeartbeatTimeoutMs))];
    CHECK(hb.type == ParamType::kU16);
    CHECK_NEAR(hb.default_value, 250.0f, 0.0);
    const ParamInfo& g2 = kParams[find_param_index(static_cast<uint16_t>(ParamId::kJ2GearRatio))];
    CHECK_NEAR(g2.default_value, 8.0f / 3.0f, 1e-6);
}

TEST_CASE("tables: enum validity and names") {
    CHECK(is_valid(Mode::kFault));
    CHECK(!is_valid(static_cast<Mode>(200)));
    CHECK(is_valid(NackCode::kNotFinite));
    CHECK(!is_valid(static_cast<NackCode>(0)));
    CHECK(!is_valid(static_cast<IkBranch>(3)));
    CHECK(std::strcmp(to_string(NackCode::kUnreachable), "UNREACHABLE") == 0);
    CHECK(std::strcmp(to_string(static_cast<Mode>(99)), "?") == 0);
    CHECK((FaultBit::kAllMask & FaultBit::kHeartbeatTimeout) != 0u);
}

TEST_CASE("tables: first_nonfinite_field finds NaN and infinity") {
    SetJointTarget t{};
    CHECK(first_nonfinite_field(t) == -1);
    t.duration_s = std::numeric_limits<float>::infinity();
    CHECK(first_nonfinite_field(t) == 1);
    t.joint_angle_rad[1] = std::nanf("");
    CHECK(first_nonfinite_field(t) == 0);
    Stop s{};
    CHECK(first_nonfinite_field(s) == -1);
}

TEST_CASE("tables: the codec writes and reads each field at its offset constant") {
    static_assert(Wrench::kTUsOffset == 0 && Wrench::kPayloadEventsOffset + 2 == Wrench::kBodyBytes, "");
    static_assert(Wrench::kPayloadKgOffset == Wrench::kModelOffset + 1, "payload after the model");
    static_assert(Wrench::kMeasuredOffset == Wrench::kPlannedOffset + WrenchState::kBytes, "");
    static_assert(SetCartesianTarget::kIkBranchOffset == 12, "after point_m_m (3 x f32)");
    Wrench w{};
    w.model = WrenchModel::kThesis;
    w.measured.force_b_n[1] = 1.0f;  // 0x3F800000
    uint8_t body[Wrench::kBodyBytes] = {};
    REQUIRE(encode_body(w, body, sizeof body) == Wrench::kBodyBytes);
    CHECK(body[Wrench::kModelOffset] == 1u);
    // A struct field is its fields in place: the struct's offsets add to the message's.
    const size_t f1 = Wrench::kMeasuredOffset + WrenchState::kForceBNOffset + 4;
    CHECK(body[f1] == 0x00u && body[f1 + 2] == 0x80u && body[f1 + 3] == 0x3Fu);
    size_t nonzero = 0;
    for (uint8_t b : body) nonzero += b != 0u ? 1u : 0u;
    CHECK(nonzero == 3u);
    Wrench back{};
    REQUIRE(decode_body(body, sizeof body, back));
    CHECK(back == w);
    Status s{};
    uint8_t sb[Status::kBodyBytes] = {};
    sb[Status::kModeOffset] = static_cast<uint8_t>(Mode::kMoving);
    sb[Status::kHeartbeatAgeMsOffset + 1] = 0x01u;  // 256, little-endian
    REQUIRE(decode_body(sb, sizeof sb, s));
    CHECK(s.mode == Mode::kMoving);
    CHECK(s.heartbeat_age_ms == 256u);
}

TEST_CASE("tables: a struct used twice is one type; its halves compare and check apart") {
    Wrench a{};
    Wrench b{};
    a.planned.combined_inertia_kgm2[5] = 2.0f;
    b.planned = a.planned;
    CHECK(a == b);
    CHECK(a.planned == b.planned && a.planned != a.measured);
    CHECK(!has_nonfinite(a.planned));
    a.measured.torque_b_nm[0] = std::numeric_limits<float>::infinity();
    CHECK(has_nonfinite(a.measured) && !has_nonfinite(a.planned));
    CHECK(first_nonfinite_field(a) == 2);  // the top-level field: measured
    uint8_t body[Wrench::kBodyBytes] = {};
    b.measured.arm_com_b_m[2] = -0.25f;
    REQUIRE(encode_body(b, body, sizeof body) == Wrench::kBodyBytes);
    WrenchState half{};
    get_fields(body + Wrench::kMeasuredOffset, half);
    CHECK(half == b.measured);
}

namespace {

// Records which handler dispatch() called; implements one per host -> firmware message (a
// message added to the schema does not compile here until it has one).
struct Recorder {
    uint8_t called = 0;
    int calls = 0;
    uint16_t seq_seen = 0;
    template <class M>
    int take(const M& m, uint16_t seq) {
        called = static_cast<uint8_t>(M::kId);
        ++calls;
        seq_seen = seq;
        bool same = false;
        golden::for_each_vector([&](const char*, uint16_t, const auto& g, const uint8_t*, size_t) {
            if constexpr (std::is_same_v<std::decay_t<decltype(g)>, M>) same = g == m;
        });
        return same ? 1 : 2;
    }
    int on_hello(const Hello& m, uint16_t s) { return take(m, s); }
    int on_heartbeat(const Heartbeat& m, uint16_t s) { return take(m, s); }
    int on_set_joint_target(const SetJointTarget& m, uint16_t s) { return take(m, s); }
    int on_set_cartesian_target(const SetCartesianTarget& m, uint16_t s) { return take(m, s); }
    int on_stop(const Stop& m, uint16_t s) { return take(m, s); }
    int on_torque(const Torque& m, uint16_t s) { return take(m, s); }
    int on_set_param(const SetParam& m, uint16_t s) { return take(m, s); }
    int on_get_param(const GetParam& m, uint16_t s) { return take(m, s); }
    int on_params_store(const ParamsStore& m, uint16_t s) { return take(m, s); }
    int on_clear_faults(const ClearFaults& m, uint16_t s) { return take(m, s); }
    int on_enter_bootloader(const EnterBootloader& m, uint16_t s) { return take(m, s); }
    int on_payload_event(const PayloadEvent& m, uint16_t s) { return take(m, s); }
};

}  // namespace

TEST_CASE("tables: dispatch calls one typed handler per host -> firmware message") {
    int host_to_fw = 0;
    int commands = 0;
    golden::for_each_vector([&](const char*, uint16_t seq, const auto& m, const uint8_t*, size_t) {
        using M = std::decay_t<decltype(m)>;
        uint8_t body[M::kBodyBytes + 1] = {};
        REQUIRE(encode_body(m, body, sizeof body) == M::kBodyBytes);
        Recorder r;
        const uint8_t id = static_cast<uint8_t>(M::kId);
        const int got = dispatch(id, body, M::kBodyBytes, r, -1, -2, seq);
        if (M::kDirection == Direction::kHostToFw) {
            ++host_to_fw;
            commands += is_command(id) ? 1 : 0;
            CHECK(got == 1);  // the right handler, with the decoded golden message
            CHECK(r.calls == 1 && r.called == id && r.seq_seen == seq);
            CHECK(dispatch(id, body, M::kBodyBytes + 1, r, -1, -2, seq) == -2);  // bad length
            CHECK(r.calls == 1);
        } else {
            CHECK(!is_command(id));
            CHECK(got == -1);  // not ours to handle: nothing called
            CHECK(r.calls == 0);
        }
    });
    size_t expected = 0;
    for (size_t i = 0; i < kMessageCount; ++i)
        expected += kMessages[i].direction == Direction::kHostToFw ? 1u : 0u;
    CHECK(static_cast<size_t>(host_to_fw) == expected);
    CHECK(commands == host_to_fw - 2);  // all but HELLO and HEARTBEAT
    CHECK(is_command(static_cast<uint8_t>(MsgId::kSetParam)));
    CHECK(!is_command(static_cast<uint8_t>(MsgId::kHello)));
    CHECK(!is_command(static_cast<uint8_t>(MsgId::kHeartbeat)));
}
