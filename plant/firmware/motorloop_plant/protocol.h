/* motorloop wire protocol, version 2 (see plant/PROTOCOL.md).
 *
 * Shared by the firmware (motorloop_plant.ino) and the host-compiled test
 * (tests/plant/test_firmware_protocol.py compiles protocol_test.c with gcc and
 * compares every byte with the Python implementation in motorloop.plant.protocol).
 * Plain C99, no allocation; works as C++ too (Arduino compiles .ino as C++).
 */
#ifndef MOTORLOOP_PROTOCOL_H
#define MOTORLOOP_PROTOCOL_H

#include <stdint.h>
#include <string.h>

#define ML_PROTOCOL_VERSION 2
#define ML_MAX_BODY 64
#define ML_HEADER 5
/* header + body + crc, COBS overhead (1 per 254), delimiter */
#define ML_MAX_RAW (ML_HEADER + ML_MAX_BODY + 2)
#define ML_MAX_WIRE (ML_MAX_RAW + ML_MAX_RAW / 254 + 3)

enum {
  ML_IDENTIFY = 0x01, ML_SET_VOLTAGE = 0x02, ML_READ = 0x03,
  ML_STREAM_START = 0x04, ML_STREAM_STOP = 0x05, ML_SET_GAINS = 0x06,
  ML_LOOP_START = 0x07, ML_LOOP_STOP = 0x08, ML_SET_REFERENCE = 0x09,
  ML_SET_WATCHDOG = 0x0A, ML_SET_LIMIT = 0x0B,
  ML_SET_PID_GAINS = 0x0C, /* the discrete PID with a filtered derivative (PROTOCOL.md) */
  ML_ACK = 0x80, ML_IDENTITY = 0x81, ML_SAMPLE = 0x82, ML_BOOT = 0x8F
};

enum { ML_OK = 0, ML_BAD_LENGTH = 1, ML_UNKNOWN_TYPE = 2, ML_OUT_OF_RANGE = 3,
       ML_NO_GAINS = 4 };

enum { ML_FLAG_LOOP = 0x01, ML_FLAG_WATCHDOG = 0x02, ML_FLAG_SATURATED = 0x04,
       ML_FLAG_STREAM = 0x08, ML_FLAG_REPLY = 0x10, ML_FLAG_OVERRUN = 0x20 };

/* SET_VOLTAGE's reacting_to that asks for no SAMPLE answer (fire and forget). */
#define ML_NO_REPLY (-2)

/* SAMPLE body size: u32 time_us, u32 sample, f32 voltage, f32 tach, f32 reference,
 * u32 latency_us, u8 flags, f32 applied (the voltage that acted over the last tick). */
#define ML_SAMPLE_SIZE 29

/* IDENTITY body before the firmware name: u8 version, u32 tick_us, f32 voltage_limit_V,
 * f32 tach_gain, u16 watchdog_ms, f32 voltage_step_V (the PWM's resolution). */
#define ML_IDENTITY_SIZE 19

/* SET_PID_GAINS body: f32 kp, b, c, ci0, ci1, ad, bd, u_min, u_max, kb. */
#define ML_PID_GAINS_SIZE 40

/* Parse results. */
enum { ML_PARSE_OK = 0, ML_PARSE_COBS = 1, ML_PARSE_SHORT = 2, ML_PARSE_LENGTH = 3,
       ML_PARSE_CRC = 4 };

typedef struct {
  uint8_t version, seq, ack, type, len;
  uint8_t body[ML_MAX_BODY];
} MlFrame;

/* CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor.
 * A byte at a time with shifts (no table, no loop over bits): on the AVR about 40 cycles
 * a byte against some 150 for the bit loop, which made a 1 kHz stream overrun the tick
 * (found on the simulated board; tests/plant/test_avr_timing.py). */
static inline uint16_t ml_crc16(const uint8_t *data, uint16_t n) {
  uint16_t crc = 0xFFFF;
  for (uint16_t i = 0; i < n; i++) {
    uint8_t x = (uint8_t)((crc >> 8) ^ data[i]);
    x ^= x >> 4;
    crc = (uint16_t)((crc << 8) ^ ((uint16_t)x << 12) ^ ((uint16_t)x << 5) ^ x);
  }
  return crc;
}

/* COBS-encode n bytes into out (no delimiter); return the encoded length. */
static inline uint16_t ml_cobs_encode(const uint8_t *in, uint16_t n, uint8_t *out) {
  uint16_t code_at = 0, w = 1;
  uint8_t code = 1;
  for (uint16_t i = 0; i < n; i++) {
    if (in[i] == 0) {
      out[code_at] = code; code_at = w++; code = 1;
      continue;
    }
    out[w++] = in[i];
    if (++code == 0xFF) { out[code_at] = code; code_at = w++; code = 1; }
  }
  out[code_at] = code;
  return w;
}

/* Decode a COBS block (no delimiter); return the length or -1 if malformed. */
static inline int ml_cobs_decode(const uint8_t *in, uint16_t n, uint8_t *out, uint16_t cap) {
  uint16_t i = 0, w = 0;
  while (i < n) {
    uint8_t code = in[i];
    if (code == 0 || i + code > n) return -1;
    for (uint8_t k = 1; k < code; k++) {
      if (w >= cap || in[i + k] == 0) return -1;
      out[w++] = in[i + k];
    }
    i += code;
    if (code != 0xFF && i < n) {
      if (w >= cap) return -1;
      out[w++] = 0;
    }
  }
  return (int)w;
}

/* Encode a frame into wire (ML_MAX_WIRE bytes) as 0x00, COBS block, 0x00; return length.
 * The leading delimiter cuts off line noise before the frame. */
static inline uint16_t ml_frame_encode(uint8_t version, uint8_t seq, uint8_t ack, uint8_t type,
                                       const uint8_t *body, uint8_t len, uint8_t *wire) {
  uint8_t raw[ML_MAX_RAW];
  if (len > ML_MAX_BODY) len = ML_MAX_BODY;
  raw[0] = version; raw[1] = seq; raw[2] = ack; raw[3] = type; raw[4] = len;
  if (len) memcpy(raw + ML_HEADER, body, len);
  uint16_t crc = ml_crc16(raw, ML_HEADER + len);
  raw[ML_HEADER + len] = (uint8_t)(crc & 0xFF);
  raw[ML_HEADER + len + 1] = (uint8_t)(crc >> 8);
  wire[0] = 0;
  uint16_t w = 1 + ml_cobs_encode(raw, ML_HEADER + len + 2, wire + 1);
  wire[w++] = 0;
  return w;
}

/* Parse one COBS block (without its delimiter) into f; return an ML_PARSE_* code. */
static inline uint8_t ml_frame_parse(const uint8_t *block, uint16_t n, MlFrame *f) {
  uint8_t raw[ML_MAX_RAW];
  int m = ml_cobs_decode(block, n, raw, sizeof raw);
  if (m < 0) return ML_PARSE_COBS;
  if (m < ML_HEADER + 2) return ML_PARSE_SHORT;
  if (raw[4] != m - ML_HEADER - 2) return ML_PARSE_LENGTH;
  uint16_t crc = (uint16_t)raw[m - 2] | ((uint16_t)raw[m - 1] << 8);
  if (crc != ml_crc16(raw, (uint16_t)(m - 2))) return ML_PARSE_CRC;
  f->version = raw[0]; f->seq = raw[1]; f->ack = raw[2]; f->type = raw[3]; f->len = raw[4];
  memcpy(f->body, raw + ML_HEADER, f->len);
  return ML_PARSE_OK;
}

/* Little-endian packing (AVR and ARM are little-endian; float is IEEE 754 binary32). */
static inline void ml_put_u16(uint8_t *p, uint16_t v) { memcpy(p, &v, 2); }
static inline void ml_put_u32(uint8_t *p, uint32_t v) { memcpy(p, &v, 4); }
static inline void ml_put_f32(uint8_t *p, float v) { memcpy(p, &v, 4); }
static inline uint16_t ml_get_u16(const uint8_t *p) { uint16_t v; memcpy(&v, p, 2); return v; }
static inline int32_t ml_get_i32(const uint8_t *p) { int32_t v; memcpy(&v, p, 4); return v; }
static inline float ml_get_f32(const uint8_t *p) { float v; memcpy(&v, p, 4); return v; }

/* The discrete PI (motorloop.discrete_pi.DiscretePI): u = kp e + I,
 * I += c0 e + c1 e_prev, output clamped to [u_min, u_max]; anti-windup by
 * back-calculation when kb > 0, else by clamping (conditional integration). */
typedef struct {
  float kp, c0, c1, u_min, u_max, kb;
  float integral, prev_error;
  uint8_t saturated;
} MlPi;

static inline void ml_pi_start(MlPi *pi, float error, float applied) {
  float held = applied < pi->u_min ? pi->u_min : (applied > pi->u_max ? pi->u_max : applied);
  pi->prev_error = error;
  pi->integral = held - (pi->kp + pi->c0 + pi->c1) * error;
}

/* The clamp and the anti-windup of an update whose unclamped output is raw and whose
 * integrator step is step (the PI's, and the PID's below). */
static inline float ml_pi_output(MlPi *pi, float raw, float step, float error) {
  /* A NaN or inf (a NaN reference) gives 0 V clipped to the limits, never the motor. */
  float safe = raw - raw == 0.0f ? raw : 0.0f;
  float out = safe < pi->u_min ? pi->u_min : (safe > pi->u_max ? pi->u_max : safe);
  pi->saturated = out != raw;
  if (pi->kb > 0.0f)
    pi->integral += step + pi->kb * (out - raw);
  else if (!(pi->saturated && (raw - out) * step > 0.0f))
    pi->integral += step;
  pi->prev_error = error;
  return out;
}

static inline float ml_pi_update(MlPi *pi, float error) {
  float step = pi->c0 * error + pi->c1 * pi->prev_error;
  float raw = pi->kp * error + pi->integral + step;
  return ml_pi_output(pi, raw, step, error);
}

/* The discrete PID with a filtered derivative and setpoint weights (SET_PID_GAINS;
 * motorloop.discrete_pi.DiscretePID): the PI above with its proportional term on
 * e_p = b r - y and the derivative D = ad D + bd (e_d - e_d_prev), e_d = c r - y, added
 * to its raw output, so the clamp and the anti-windup are the PI's (kp, c0 = ci0,
 * c1 = ci1, u_min, u_max, kb in pi). Every operation is one float32 rounding, in this
 * order: motorloop.plant.firmware_kernel.Float32PID repeats it bit for bit. */
typedef struct {
  MlPi pi;
  float b, c, ad, bd;
  float derivative, prev_ed;
  float r, br, cr; /* the reference last seen, b r and c r: recomputed when it changes */
} MlPid;

/* b r and c r for this reference: the same products as computed afresh (a float product
 * is a function of its operands), two multiplications (some 400 cycles on the AVR) saved
 * on the ticks where the reference holds. A NaN reference never equals itself. */
static inline void ml_pid_weigh(MlPid *pid, float reference) {
  if (reference != pid->r) {
    pid->r = reference;
    pid->br = pid->b * reference;
    pid->cr = pid->c * reference;
  }
}

/* Bumpless: the first update on the same reference and measurement gives `applied`
 * (clamped to the limits), with the derivative at rest (no kick). */
static inline void ml_pid_start(MlPid *pid, float reference, float measurement, float applied) {
  MlPi *pi = &pid->pi;
  float held = applied < pi->u_min ? pi->u_min : (applied > pi->u_max ? pi->u_max : applied);
  float error = reference - measurement;
  pid->r = reference;
  pid->br = pid->b * reference;
  pid->cr = pid->c * reference;
  float ep = pid->br - measurement;
  pid->derivative = 0.0f;
  pid->prev_ed = pid->cr - measurement;
  pi->prev_error = error;
  pi->integral = held - pi->kp * ep - (pi->c0 + pi->c1) * error;
}

static inline float ml_pid_update(MlPid *pid, float reference, float measurement) {
  MlPi *pi = &pid->pi;
  ml_pid_weigh(pid, reference);
  float error = reference - measurement;
  float ep = pid->br - measurement;
  float ed = pid->cr - measurement;
  pid->derivative = pid->ad * pid->derivative + pid->bd * (ed - pid->prev_ed);
  pid->prev_ed = ed;
  float step = pi->c0 * error + pi->c1 * pi->prev_error;
  float raw = pi->kp * ep + pi->integral + step + pid->derivative;
  return ml_pi_output(pi, raw, step, error);
}

/* Whether x is finite (not NaN, not inf), without math.h. */
static inline uint8_t ml_finite(float x) { return x - x == 0.0f; }

/* Whether PI gains are ones the device runs: finite, output limits ordered within +/-limit,
 * 0 <= kb <= 1 (a tracking time no shorter than the tick: above 1 back-calculation rings,
 * from 2 on it diverges; else SET_GAINS is OUT_OF_RANGE). */
static inline uint8_t ml_pi_valid(const MlPi *pi, float limit) {
  return ml_finite(pi->kp) && ml_finite(pi->c0) && ml_finite(pi->c1) && pi->u_min >= -limit &&
         pi->u_min < pi->u_max && pi->u_max <= limit && pi->kb >= 0.0f && pi->kb <= 1.0f;
}

/* Whether PID gains are ones the device runs: its PI's (ml_pi_valid), the setpoint weights
 * and the filter's input gain finite, and a stable filter, |ad| < 1 (else SET_PID_GAINS is
 * OUT_OF_RANGE). */
static inline uint8_t ml_pid_valid(const MlPid *g, float limit) {
  return ml_pi_valid(&g->pi, limit) && ml_finite(g->b) && ml_finite(g->c) &&
         ml_finite(g->bd) && g->ad > -1.0f && g->ad < 1.0f;
}

/* The 8-bit PWM's duty within a voltage limit (motorloop.limits.quantise_voltage): the
 * nearest of the 255 steps of `supply` to |v|, capped at the largest step within the limit,
 * so that rounding to the PWM never passes the limit (0.5 V at 12 V: duty 10, 0.4706 V,
 * not the nearest, 11, 0.5176 V). */

/* A positive normal float as mantissa * 2^exponent, the mantissa a 24-bit integer. */
static inline int16_t ml_f32_parts(float v, uint32_t *mantissa) {
  uint32_t bits;
  memcpy(&bits, &v, 4);
  *mantissa = (bits & 0x7FFFFFUL) | 0x800000UL;
  return (int16_t)((bits >> 23) & 0xFF) - 150;
}

/* Whether k steps (k supply / 255) stay within limit (both > 0, finite), exactly: in
 * float32 the product's rounding could put the last step a few nV past the limit. */
static inline uint8_t ml_pwm_steps_within(uint16_t k, float limit, float supply) {
  if (k == 0) return 1;
  uint32_t ms, ml;
  int16_t shift = (int16_t)(ml_f32_parts(supply, &ms) - ml_f32_parts(limit, &ml));
  uint64_t steps = (uint64_t)k * ms, bound = (uint64_t)ml * 255u; /* both < 2^33 */
  if (shift > 24) return 0; /* the limit is far below one step */
  if (shift < -24) return 1; /* far above the supply */
  if (shift >= 0) steps <<= shift;
  else bound <<= -shift;
  return steps <= bound;
}

/* The largest duty whose voltage stays within limit (0: not even one step does). Run when
 * the limit changes, not every tick: its 64-bit arithmetic costs a few hundred cycles. */
static inline uint8_t ml_pwm_cap(float limit, float supply) {
  if (!(limit > 0.0f && limit - limit == 0.0f)) return 0;
  float guess = limit * (255.0f / supply);
  uint16_t k = guess >= 255.0f ? 255 : (uint16_t)guess;
  while (k < 255 && ml_pwm_steps_within((uint16_t)(k + 1), limit, supply)) k++;
  while (k > 0 && !ml_pwm_steps_within(k, limit, supply)) k--;
  return (uint8_t)k;
}

/* The duty for v: the nearest step (halves up; no float division), at most cap. */
static inline uint8_t ml_pwm_duty(float v, float supply, uint8_t cap) {
  float a = v < 0.0f ? -v : v;
  float steps = a * (255.0f / supply) + 0.5f;
  if (steps != steps) return 0; /* NaN: 0 V, as clamp_voltage */
  return steps < (float)cap ? (uint8_t)steps : cap;
}

#endif /* MOTORLOOP_PROTOCOL_H */
