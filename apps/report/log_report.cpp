#include "report/log_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <set>
#include <sstream>

namespace rectify::report {

using rectify::apps::decode_checked;
using rectify::apps::max_encoded_size;
using rectify::apps::WireError;

namespace {

uint32_t be32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) << 24 | static_cast<uint32_t>(p[1]) << 16 | static_cast<uint32_t>(p[2]) << 8 |
         static_cast<uint32_t>(p[3]);
}
int32_t be32s(const uint8_t* p) {
  const uint32_t u = be32(p);
  int32_t v;
  std::memcpy(&v, &u, sizeof v);
  return v;
}
int64_t be64s(const uint8_t* p) {
  const uint64_t u = static_cast<uint64_t>(be32(p)) << 32 | be32(p + 4);
  int64_t v;
  std::memcpy(&v, &u, sizeof v);
  return v;
}

// Channel names come from the file: print them without control bytes.
std::string printable(const std::string& s) {
  std::string out;
  for (unsigned char c : s) {
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      char hex[5];
      std::snprintf(hex, sizeof hex, "\\x%02x", c);
      out += hex;
    }
  }
  return out;
}

// Control and non-ASCII bytes as \u00XX (each byte as itself, Latin-1): valid JSON whatever came.
std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (unsigned char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += static_cast<char>(c);
    } else if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\u%04x", c);
      out += hex;
    }
  }
  return out + "\"";
}

const char* state_name(int8_t state) {
  static const char* names[] = {"WAITING",  "TRACKING",         "STALE",    "RAMP_OUT", "LOST",
                                "DISABLED", "KINEMATICS_FAULT", "SERVO_GAP"};
  return state >= 0 && state < static_cast<int8_t>(sizeof names / sizeof names[0]) ? names[state] : "unknown";
}

const char* robot_link_name(int8_t link) {
  static const char* names[] = {"NONE", "LOCKED", "REFUSED", "LOST", "STANDBY"};
  return link >= 0 && link < static_cast<int8_t>(sizeof names / sizeof names[0]) ? names[link] : "unknown";
}

// The counters of rectify_status_t, by name, in its order.
std::vector<std::pair<const char*, int64_t>> status_counters(const rectify::rectify_status_t& m) {
  return {{"measurements_accepted", m.measurements_accepted},
          {"measurements_empty", m.measurements_empty},
          {"rejected_nonfinite", m.rejected_nonfinite},
          {"rejected_implausible", m.rejected_implausible},
          {"rejected_duplicate", m.rejected_duplicate},
          {"rejected_out_of_order", m.rejected_out_of_order},
          {"rejected_future", m.rejected_future},
          {"rejected_mask", m.rejected_mask},
          {"rejected_wrong_length", m.rejected_wrong_length},
          {"step_errors", m.step_errors},
          {"kinematics_faults", m.kinematics_faults},
          {"rejected_malformed", m.rejected_malformed},
          {"rejected_jump", m.rejected_jump},
          {"rejected_params", m.rejected_params},
          {"rejected_seq_jump", m.rejected_seq_jump},
          {"servo_gaps", m.servo_gaps},
          {"command_step_limited", m.command_step_limited},
          {"deadline_misses", m.deadline_misses},
          {"robot_timeouts", m.robot_timeouts},
          {"foreign_commands", m.foreign_commands},
          {"rejected_other_sensor", m.rejected_other_sensor},
          {"seam_points", m.seam_points},
          {"seam_overflows", m.seam_overflows},
          {"seam_unplaced", m.seam_unplaced},
          {"path_jumps", m.path_jumps},
          {"tick_rate_off", m.tick_rate_off}};
}

}  // namespace

// ---- LogReader ----

LogReader::LogReader(std::istream& in, DataLimit limit) : in_(in), limit_(std::move(limit)) {
  in_.seekg(0, std::ios::end);
  const std::streamoff end = in_.tellg();
  in_.seekg(0, std::ios::beg);
  size_ = end > 0 ? static_cast<int64_t>(end) : 0;
  if (!in_) size_ = 0;
}

bool LogReader::read(void* dst, size_t n) {
  in_.read(static_cast<char*>(dst), static_cast<std::streamsize>(n));
  if (static_cast<size_t>(in_.gcount()) != n) return false;
  pos_ += static_cast<int64_t>(n);
  return true;
}

bool LogReader::skip(size_t n) {
  in_.seekg(static_cast<std::streamoff>(n), std::ios::cur);
  pos_ += static_cast<int64_t>(n);
  return static_cast<bool>(in_);
}

bool LogReader::resync(int64_t from) {
  // Chunked search for the 4 sync bytes; the last 3 bytes of a chunk are
  // searched again at the start of the next, so a word across a boundary is found.
  const uint8_t sync[4] = {0xED, 0xA1, 0xDA, 0x01};
  in_.clear();
  int64_t at = from;
  std::vector<uint8_t>& buf = scan_;
  if (buf.empty()) buf.resize(static_cast<size_t>(std::min<int64_t>(64 * 1024, std::max<int64_t>(size_, 4))));
  while (at + 4 <= size_) {
    in_.seekg(static_cast<std::streamoff>(at), std::ios::beg);
    const size_t want = static_cast<size_t>(std::min<int64_t>(static_cast<int64_t>(buf.size()), size_ - at));
    in_.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(want));
    const size_t got = static_cast<size_t>(in_.gcount());
    if (got < 4) break;
    const uint8_t* hit = std::search(buf.data(), buf.data() + got, sync, sync + 4);
    if (hit != buf.data() + got) {
      const int64_t found = at + (hit - buf.data());
      in_.clear();
      in_.seekg(static_cast<std::streamoff>(found), std::ios::beg);
      pos_ = found;
      return true;
    }
    at += static_cast<int64_t>(got) - 3;
  }
  in_.clear();
  in_.seekg(0, std::ios::end);
  pos_ = size_;
  return false;
}

bool LogReader::next(LogEvent& ev) {
  for (;;) {
    const int64_t start = pos_;
    const int64_t left = size_ - start;
    if (left <= 0) return false;
    if (left < static_cast<int64_t>(kLogHeaderBytes)) {
      damage_.truncated_bytes += left;
      skip(static_cast<size_t>(left));
      return false;
    }
    uint8_t h[kLogHeaderBytes];
    if (!read(h, sizeof h)) {
      damage_.truncated_bytes += left;
      pos_ = size_;
      return false;
    }
    const int32_t channel_len = be32s(h + 20);
    const int32_t data_len = be32s(h + 24);
    const bool plausible =
        be32(h) == kLogSyncWord && channel_len >= 1 && channel_len <= kMaxChannelBytes && data_len >= 0;
    if (!plausible) {
      ++damage_.bad_headers;
      const bool found = resync(start + 1);
      damage_.skipped_bytes += pos_ - start;
      if (!found) return false;
      continue;
    }
    const int64_t body = static_cast<int64_t>(channel_len) + data_len;
    if (body > size_ - pos_) {
      // Runs past the end of the file: the last event, cut short, unless
      // another event starts inside it (then its header was damaged).
      if (!resync(start + 1)) {
        damage_.truncated_bytes += left;
        return false;
      }
      ++damage_.bad_headers;
      damage_.skipped_bytes += pos_ - start;
      continue;
    }
    ev.eventnum = be64s(h + 4);
    ev.timestamp = be64s(h + 12);
    ev.channel.resize(static_cast<size_t>(channel_len));
    if (!read(ev.channel.data(), ev.channel.size())) {
      damage_.truncated_bytes += left;
      pos_ = size_;
      return false;
    }
    ev.datalen = data_len;
    const size_t n = static_cast<size_t>(data_len);
    if (n <= limit_(ev.channel)) {
      ev.data.resize(n);
      if (n && !read(ev.data.data(), n)) {
        damage_.truncated_bytes += left;
        pos_ = size_;
        return false;
      }
      ev.data_read = true;
    } else {
      ev.data.clear();
      ev.data_read = false;
      skip(n);
    }
    ++events_;
    return true;
  }
}

// ---- LogAnalysis ----

// Up to this much more than the largest valid message is still read, so a
// message with a few stray bytes is refused as trailing_bytes (what it is),
// not too_large; the allocation stays bounded either way.
constexpr size_t kReadSlack = 64 * 1024;

size_t LogAnalysis::data_limit(const std::string& channel) const {
  if (channel == ch_.seam_offset) return max_encoded_size<rectify::seam_offset_t>() + kReadSlack;
  if (channel == ch_.joint_state) return max_encoded_size<rectify::joint_state_t>() + kReadSlack;
  if (channel == ch_.robot_state) return max_encoded_size<rectify::robot_state_t>() + kReadSlack;
  if (channel == ch_.sim_truth) return max_encoded_size<rectify::sim_truth_t>() + kReadSlack;
  if (channel == ch_.joint_command) return max_encoded_size<rectify::joint_command_t>() + kReadSlack;
  if (channel == ch_.status) return max_encoded_size<rectify::rectify_status_t>() + kReadSlack;
  return 0;
}

void LogAnalysis::add(const LogEvent& ev) {
  ++events_;
  ++counts_[ev.channel].events;
  const std::string& ch = ev.channel;
  if (!ev.data_read) {
    // Larger than any valid message of the channel's type (channels the
    // report does not read are skipped the same way, and are not refused).
    if (data_limit(ch) > 0) refuse(ch, WireError::kTooLarge);
    return;
  }
  const uint8_t* data = ev.data.data();
  const size_t size = ev.data.size();
  if (ch == ch_.seam_offset) {
    rectify::seam_offset_t m{};
    if (WireError e = decode_checked(data, size, m); e != WireError::kOk) return refuse(ch, e);
    add_seam(m);
  } else if (ch == ch_.joint_state) {
    rectify::joint_state_t m{};
    if (WireError e = decode_checked(data, size, m); e != WireError::kOk) return refuse(ch, e);
    add_state(m.tick, m.utime, nullptr);
  } else if (ch == ch_.robot_state) {
    rectify::robot_state_t m{};
    if (WireError e = decode_checked(data, size, m); e != WireError::kOk) return refuse(ch, e);
    add_state(m.tick, m.utime, &m.programmed);
  } else if (ch == ch_.sim_truth) {
    rectify::sim_truth_t m{};
    if (WireError e = decode_checked(data, size, m); e != WireError::kOk) return refuse(ch, e);
    TickData& t = *tick_data(m.tick);
    t.have_truth = true;
    t.rec.path_distance_m = m.path_distance;
    t.rec.true_y_m = m.true_error[1];
    t.rec.true_z_m = m.true_error[2];
    t.rec.true_rx_rad = m.true_error[3];
    t.rec.true_ry_rad = m.true_error[4];
  } else if (ch == ch_.joint_command) {
    rectify::joint_command_t m{};
    if (WireError e = decode_checked(data, size, m); e != WireError::kOk) return refuse(ch, e);
    TickData& t = *tick_data(m.tick);
    if (t.have_command) return;
    t.have_command = true;
    t.programmed = m.programmed;
  } else if (ch == ch_.status) {
    rectify::rectify_status_t m{};
    if (WireError e = decode_checked(data, size, m); e != WireError::kOk) return refuse(ch, e);
    ++statuses_;
    const bool standby = m.robot_link == rectify::rectify_status_t::ROBOT_STANDBY;
    last_status_ = m;
    if (!standby) last_commanding_ = m;
    TickData* found = tick_data(m.tick, /*create=*/false);
    if (!found) return;  // hello messages before the run
    // A controller standing by (another commands the robot) answered nothing: its status is not the tick's.
    if (m.robot_link == rectify::rectify_status_t::ROBOT_STANDBY) return;
    TickData& t = *found;
    t.rec.correction_y_m = m.task_correction[1];
    t.rec.correction_z_m = m.task_correction[2];
    t.rec.state = m.state;
    t.rec.limits = static_cast<uint32_t>(m.limits);
  }
}

// A state this many ticks from the last one (either way) continues its
// stream (re-published, delivered out of order, a few lost); one farther
// off is a restart (back), a gap (ahead) or a stray, and the next state says
// which, as rectify-controller's RobotLink decides.
constexpr uint64_t kStreamTicks = 25;
constexpr size_t kMaxHeld = 64;  // messages held for a state off the stream, at most (ticks)

bool near(int64_t a, int64_t b) {
  const uint64_t d = a >= b ? static_cast<uint64_t>(a) - static_cast<uint64_t>(b)
                            : static_cast<uint64_t>(b) - static_cast<uint64_t>(a);
  return d <= kStreamTicks;
}

void LogAnalysis::add_seam(const rectify::seam_offset_t& m) {
  constexpr int32_t kYZ = rectify::seam_offset_t::AXIS_Y | rectify::seam_offset_t::AXIS_Z;
  const bool measured = (m.valid_mask & kYZ) != 0;
  bool finite = true;
  for (int axis = 0; axis < 6; ++axis)
    if (m.valid_mask & (1 << axis)) finite = finite && std::isfinite(m.offset[axis]);
  if (seam_sensor_.empty()) {
    if (measured && finite) seam_sensor_ = m.sensor_id;  // the first sensor with a seam, as the controller follows
  } else if (m.sensor_id != seam_sensor_) {
    ++other_sensor_samples_;
    return;
  }
  if (!finite) ++nonfinite_samples_;
  pending_ = m;
  pending_finite_ = finite;
}

LogAnalysis::TickData& LogAnalysis::held(int64_t tick) {
  if (held_.size() >= kMaxHeld && held_.count(tick) == 0) held_.clear();
  return held_[tick];
}

LogAnalysis::TickData* LogAnalysis::tick_data(int64_t tick, bool create) {
  if (!any_state_ || near(tick, last_state_tick_)) {
    if (create) return &ticks_[{stream_, tick}];
    auto it = ticks_.find({stream_, tick});
    return it == ticks_.end() ? nullptr : &it->second;
  }
  if (create) return &held(tick);
  auto it = held_.find(tick);
  return it == held_.end() ? nullptr : &it->second;
}

void LogAnalysis::add_state(int64_t tick, int64_t utime, const std::vector<double>* programmed) {
  if (!any_state_ || near(tick, last_state_tick_)) {
    if (candidate_) {  // the one off the stream was a stray: the stream went on
      ++stray_states_;
      candidate_.reset();
      held_.clear();
    }
    any_state_ = true;
    last_state_tick_ = tick;
    return record_state(ticks_[{stream_, tick}], tick, utime, programmed);
  }
  if (candidate_ && near(tick, *candidate_)) {
    // Continued: a robot that restarted (back: a new stream) or a gap in this one (ahead).
    if (*candidate_ < last_state_tick_) ++stream_;
    for (auto& [k, d] : held_)
      if (near(k, *candidate_)) ticks_.try_emplace({stream_, k}, std::move(d));
    held_.clear();
    candidate_.reset();
    last_state_tick_ = tick;
    return record_state(ticks_[{stream_, tick}], tick, utime, programmed);
  }
  if (candidate_) ++stray_states_;
  for (auto it = held_.begin(); it != held_.end();) it = near(it->first, tick) ? std::next(it) : held_.erase(it);
  candidate_ = tick;
  record_state(held(tick), tick, utime, programmed);
}

void LogAnalysis::record_state(TickData& t, int64_t tick, int64_t utime, const std::vector<double>* programmed) {
  if (t.have_state) return;  // re-published (lockstep) state
  t.have_state = true;
  t.rec.tick = tick;
  t.rec.t_s = static_cast<double>(utime) * 1e-6;
  if (programmed) t.state_programmed = *programmed;
  if (pending_) {
    const rectify::seam_offset_t& m = *pending_;
    t.rec.measured = true;
    t.rec.measured_valid =
        pending_finite_ && (m.valid_mask & (rectify::seam_offset_t::AXIS_Y | rectify::seam_offset_t::AXIS_Z)) != 0;
    t.rec.measured_y_m = pending_finite_ ? m.offset[1] : 0.0;
    t.rec.measured_z_m = pending_finite_ ? m.offset[2] : 0.0;
    t.rec.measured_capture_utime = m.utime;
    pending_.reset();
  }
}

LogSummary LogAnalysis::finish(const LogDamage& damage) {
  LogSummary s;
  s.channels = counts_;
  s.damage = damage;
  s.events = events_;
  s.seam_sensor = seam_sensor_;
  s.seam_sensor_given = seam_sensor_given_;
  s.other_sensor_samples = other_sensor_samples_;
  s.nonfinite_samples = nonfinite_samples_;
  s.stray_states = stray_states_ + (candidate_ ? 1 : 0);
  s.controller = last_status_;
  if (last_status_ && last_status_->robot_link == rectify::rectify_status_t::ROBOT_STANDBY)
    s.commanding_controller = last_commanding_;
  s.statuses = statuses_;
  // Moving = the programmed joints changed since the previous tick of the stream, as in the live loop:
  // those of the commands (a tick without one does not move), in a stream without any those of ROBOT_STATE.
  std::set<int64_t> commanded;
  for (const auto& [key, t] : ticks_)
    if (t.have_command) commanded.insert(key.first);
  const std::vector<double>* prev = nullptr;
  int64_t stream = -1;
  double first_t = 0.0, last_t = 0.0;
  for (auto& [key, t] : ticks_) {
    if (!t.have_state) continue;
    if (key.first != stream) {
      if (stream >= 0) s.duration_s += last_t - first_t;
      stream = key.first;
      ++s.streams;
      prev = nullptr;
      first_t = t.rec.t_s;
    }
    last_t = t.rec.t_s;
    const std::vector<double>* programmed = commanded.count(key.first)
                                                ? (t.have_command ? &t.programmed : nullptr)
                                                : (t.state_programmed.empty() ? nullptr : &t.state_programmed);
    t.rec.moving = prev && programmed && !prev->empty() && *prev != *programmed;
    if (programmed) prev = programmed;
    s.have_truth = s.have_truth || t.have_truth;
    s.records.push_back(t.rec);
  }
  if (stream >= 0) s.duration_s += last_t - first_t;
  s.summary = rectify::summarise(s.records);
  return s;
}

LogSummary analyse_log(std::istream& in, const rectify::apps::Channels& ch, const std::string& seam_sensor) {
  LogAnalysis analysis(ch, seam_sensor);
  LogReader reader(in, [&analysis](const std::string& channel) { return analysis.data_limit(channel); });
  LogEvent ev;
  while (reader.next(ev)) analysis.add(ev);
  return analysis.finish(reader.damage());
}

// ---- output ----

std::string format_summary(const LogSummary& s, const std::string& log_name, const rectify::apps::Channels& ch) {
  std::ostringstream o;
  char line[512];
  std::snprintf(line, sizeof line, "rectify-report %s: %zu ticks, %.1f s\n", log_name.c_str(), s.records.size(),
                s.duration_s);
  o << line;
  if (s.streams > 1)
    o << "  " << s.streams << " robot streams (its ticks started again " << s.streams - 1
      << " time(s): a restart), each summarised in tick order\n";
  if (!s.seam_sensor.empty() || s.seam_sensor_given) {
    o << "  seam sensor '" << printable(s.seam_sensor.substr(0, 255)) << "' ("
      << (s.seam_sensor_given ? "as given" : "the first with a measured axis") << ")";
    if (s.other_sensor_samples) o << "; " << s.other_sensor_samples << " samples of other sensors left out";
    o << '\n';
  }
  if (s.stray_states)
    o << "  " << s.stray_states << " robot state(s) off the stream, not continued by the next: left out\n";
  if (s.nonfinite_samples)
    o << "  " << s.nonfinite_samples << " seam samples with a non-finite offset on a measured axis: counted invalid\n";
  for (const auto& [name, c] : s.channels) {
    std::snprintf(line, sizeof line, "  %-24s %8lld messages", printable(name).c_str(),
                  static_cast<long long>(c.events));
    o << line;
    if (const int64_t bad = c.malformed_total()) {
      o << " (" << bad << " refused:";
      const char* sep = " ";
      for (int k = 1; k < rectify::apps::kWireErrorCount; ++k)
        if (c.malformed[static_cast<size_t>(k)]) {
          o << sep << c.malformed[static_cast<size_t>(k)] << ' '
            << rectify::apps::wire_error_name(static_cast<WireError>(k));
          sep = ", ";
        }
      o << ")";
    }
    o << '\n';
  }
  if (const int64_t bad = s.malformed_total())
    o << "  " << bad << " of " << s.events << " events refused as malformed (not decoded, not in the summary)\n";
  if (s.damage.bad_headers)
    o << "  log damaged: " << s.damage.bad_headers << " bad event header(s), " << s.damage.skipped_bytes
      << " bytes skipped\n";
  if (s.damage.truncated_bytes)
    o << "  log truncated: the last " << s.damage.truncated_bytes << " bytes are an incomplete event\n";
  if (s.records.empty()) return o.str();
  const rectify::RunSummary& m = s.summary;
  o << "  lateral x_E over the seam    RMS (mm)   max |x_E| (mm)\n";
  std::snprintf(line, sizeof line, "    measured (sensor, %5lld)  %9.4f   %9.4f\n",
                static_cast<long long>(m.samples_measured), m.rms_measured_mm, m.max_measured_mm);
  o << line;
  if (s.have_truth) {
    std::snprintf(line, sizeof line, "    true (every tick)         %9.4f   %9.4f\n", m.rms_true_mm, m.max_true_mm);
    o << line;
  } else {
    o << "    true error: no " << ch.sim_truth << " in this log (a real robot's): measured only\n";
  }
  o << "  invalid frames " << m.samples_invalid << '\n';
  auto status_lines = [&](const rectify::rectify_status_t& c, const char* which) {
    std::snprintf(line, sizeof line, "  %s (of %lld; tick %lld): %s, %s, robot %s; robot tick period %.3f ms\n", which,
                  static_cast<long long>(s.statuses), static_cast<long long>(c.tick), state_name(c.state),
                  c.enabled ? "enabled" : "disabled", robot_link_name(c.robot_link), c.robot_period_us * 1e-3);
    o << line;
    if (!c.last_error.empty()) {
      std::snprintf(line, sizeof line, "    last error (at %.3f s): ", static_cast<double>(c.last_error_utime) * 1e-6);
      o << line << '\'' << printable(c.last_error.substr(0, 255)) << "'\n";
    }
    o << "    counted:";
    const char* sep = " ";
    for (const auto& [name, n] : status_counters(c))
      if (n != 0) o << sep << name << ' ' << n, sep = ", ";
    o << (*sep == ' ' ? " nothing" : "") << '\n';
  };
  if (s.controller) status_lines(*s.controller, "controller, its last STATUS");
  if (s.commanding_controller) status_lines(*s.commanding_controller, "the last STATUS of a controller commanding");
  return o.str();
}

std::string summary_json(const LogSummary& s) {
  std::string extra = "\"ticks\": " + std::to_string(s.records.size()) + ", \"streams\": " + std::to_string(s.streams) +
                      ", \"other_sensor_samples\": " + std::to_string(s.other_sensor_samples) +
                      ", \"nonfinite_samples\": " + std::to_string(s.nonfinite_samples) +
                      ", \"stray_states\": " + std::to_string(s.stray_states) +
                      ", \"have_truth\": " + (s.have_truth ? "true" : "false") +
                      ", \"events\": " + std::to_string(s.events) +
                      ", \"refused_events\": " + std::to_string(s.malformed_total()) +
                      ", \"log_bad_headers\": " + std::to_string(s.damage.bad_headers) +
                      ", \"log_skipped_bytes\": " + std::to_string(s.damage.skipped_bytes) +
                      ", \"log_truncated_bytes\": " + std::to_string(s.damage.truncated_bytes) +
                      ", \"statuses\": " + std::to_string(s.statuses);
  auto status_json = [](const rectify::rectify_status_t& c) {
    char period[32];
    std::snprintf(period, sizeof period, "%.17g", c.robot_period_us);
    std::string o = std::string("{\"tick\": ") + std::to_string(c.tick) + ", \"state\": \"" + state_name(c.state) +
                    "\", \"enabled\": " + (c.enabled ? "true" : "false") + ", \"robot_link\": \"" +
                    robot_link_name(c.robot_link) +
                    "\", \"robot_period_us\": " + (std::isfinite(c.robot_period_us) ? period : "null") +
                    ", \"last_error\": " + json_string(c.last_error) +
                    ", \"last_error_utime\": " + std::to_string(c.last_error_utime);
    for (const auto& [name, n] : status_counters(c)) o += std::string(", \"") + name + "\": " + std::to_string(n);
    return o + "}";
  };
  if (s.controller) extra += ", \"controller\": " + status_json(*s.controller);
  if (s.commanding_controller) extra += ", \"commanding_controller\": " + status_json(*s.commanding_controller);
  return rectify::summary_json(s.summary, extra);
}

}  // namespace rectify::report
