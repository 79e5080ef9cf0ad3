// motorloop reference firmware: the lab motor bench on an Arduino-class board.
//
// - H-bridge (L298N / DRV8871 style): PWM on PIN_PWM, direction on PIN_IN1/PIN_IN2.
// - Speed: a tachometer on PIN_TACH through a +/-10 V -> 0..5 V divider (default), or a
//   quadrature encoder on pins 2/3 (#define USE_ENCODER).
// - Every 1 ms (TICK_US): read the sensor, run the watchdog and the device-side loop (the
//   PI of SET_GAINS, or the PID with its filtered derivative of SET_PID_GAINS), update the
//   PWM, and stream a sample when asked.
// - The protocol (plant/PROTOCOL.md) is in protocol.h, shared with the host-side test.
// - Watchdog: no valid command for watchdog_ms (default 100 ms) -> 0 V.
// - The voltage limit holds at the pins: every output is clamped to limit_v (the firmware's
//   VOLTAGE_LIMIT_V, or the lower one the host set with SET_LIMIT) and the PWM duty is
//   capped at the largest step within it, so rounding to the 8-bit PWM never passes it
//   (0.5 V was duty 11, 0.5176 V; now 10, 0.4706 V). motorloop.limits.quantise_voltage is
//   the same rule on the host.
// - Overruns: a tick that starts a whole tick late is counted, skipped (the sample count
//   stays device time) and reported in the next sample (ML_FLAG_OVERRUN), never hidden.
// - Trace pins A1..A5 (PORTC 1..5) are high while the tick, the ADC read, the PI, a
//   sample's send and a command's handling run: a scope (or the simulator,
//   plant/firmware/simavr_harness.c) measures each in cycles.
//
// Build and flash: see docs/plant.md ("Flashing the firmware").

#include "protocol.h"

#ifndef ML_BAUD
#define ML_BAUD 1000000UL  // 115200 cannot carry 500 Hz of round trips; see docs
#endif
#define TICK_US 1000UL
#define SUPPLY_V 12.0f        // H-bridge supply: duty = |v| / SUPPLY_V
#define VOLTAGE_LIMIT_V 5.0f  // the device-side limit (the lab's +/-5 V)
#define TACH_GAIN -0.02f      // V per rad/s, as calibrated on the bench
#define TACH_FULL_SCALE 10.0f // +/-10 V maps to 0..5 V at the ADC
#define FIRMWARE_NAME "motorloop-firmware 2.1"  // 2.1: SET_PID_GAINS runs the PID

const uint8_t PIN_PWM = 9, PIN_IN1 = 7, PIN_IN2 = 8, PIN_TACH = A0;

#if defined(__AVR_ATmega328P__)
enum { TRACE_TICK = 1, TRACE_ADC = 2, TRACE_PI = 3, TRACE_SEND = 4, TRACE_COMMAND = 5 };
#define TRACE_ON(bit) (PORTC |= _BV(bit))  // sbi: 2 cycles, no effect on the timing measured
#define TRACE_OFF(bit) (PORTC &= ~_BV(bit))
#else
#define TRACE_ON(bit)
#define TRACE_OFF(bit)
#endif

#ifdef USE_ENCODER
// 1024 lines, both edges of channel A (x2 decoding), per radian.
#define ENCODER_COUNTS_PER_RAD (1024.0f * 2.0f / 6.283185f)
volatile long encoder_count = 0;
long last_count = 0;
uint32_t last_read_us = 0;
#if defined(__AVR_ATmega328P__)
// INT0 from its own vector, A and B read at once from PIND: attachInterrupt's dispatch
// and two digitalRead()s cost some 250 cycles an edge, and at the lab motor's 90 rad/s
// (29,000 edges a second on A) the tick overran half the time (found on the simulated
// board, tests/plant/test_avr_board.py). This costs about 40.
ISR(INT0_vect) {
  uint8_t d = PIND;
  encoder_count += ((d >> 2) ^ (d >> 3)) & 1 ? -1 : 1;  // +1 when A == B after A's edge
}
static void encoder_begin() {
  EICRA = (EICRA & ~(_BV(ISC01) | _BV(ISC00))) | _BV(ISC00);  // INT0 on any change
  EIFR = _BV(INTF0);
  EIMSK |= _BV(INT0);
}
#else
void encoder_isr() { encoder_count += (digitalRead(2) == digitalRead(3)) ? 1 : -1; }
static void encoder_begin() { attachInterrupt(digitalPinToInterrupt(2), encoder_isr, CHANGE); }
#endif
#endif

#if defined(__AVR_ATmega328P__)
// UART0 without the Arduino core's Serial: its write() and interrupt cost some 250
// cycles a byte, so one 38-byte sample took 9,400 of the tick's 16,000 cycles and a
// 1 kHz stream overran every tick (measured on the simulated board,
// tests/plant/test_avr_timing.py). These rings cost about 50 cycles a byte.
#define RING 128  // a power of two: three SAMPLE frames fit
static volatile uint8_t rx_ring[RING], tx_ring[RING];
static volatile uint8_t rx_head = 0, rx_tail = 0, tx_head = 0, tx_tail = 0;

ISR(USART_RX_vect) {
  uint8_t c = UDR0, next = (rx_head + 1) & (RING - 1);
  if (next != rx_tail) {  // else dropped: the frame it belonged to fails its CRC
    rx_ring[rx_head] = c;
    rx_head = next;
  }
}

ISR(USART_UDRE_vect) {
  uint8_t t = tx_tail;
  if (t == tx_head) {  // a stray enable: uart_write's read-modify-write of UCSR0B is not
    UCSR0B &= ~_BV(UDRIE0);  // atomic, so it may set UDRIE0 just after this cleared it
    return;
  }
  UDR0 = tx_ring[t];
  tx_tail = t = (t + 1) & (RING - 1);
  if (t == tx_head) UCSR0B &= ~_BV(UDRIE0);
}

static void uart_begin(uint32_t baud) {
  uint16_t ubrr = (uint16_t)((F_CPU / 4 / baud - 1) / 2);  // double speed, as the core does
  UCSR0A = _BV(U2X0);
  UBRR0H = ubrr >> 8;
  UBRR0L = ubrr & 0xFF;
  UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);  // 8N1
  UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

static void uart_write(const uint8_t *p, uint16_t n) {
  for (uint16_t i = 0; i < n; i++) {
    uint8_t next = (tx_head + 1) & (RING - 1);
    while (next == tx_tail) {  // full: wait for the line (a frame is sent whole)
      UCSR0B |= _BV(UDRIE0);
    }
    tx_ring[tx_head] = p[i];
    tx_head = next;
  }
  UCSR0B |= _BV(UDRIE0);
}

static int uart_read() {
  if (rx_head == rx_tail) return -1;
  uint8_t c = rx_ring[rx_tail];
  rx_tail = (rx_tail + 1) & (RING - 1);
  return c;
}
#else
static void uart_begin(uint32_t baud) { Serial.begin(baud); }
static void uart_write(const uint8_t *p, uint16_t n) { Serial.write(p, n); }
static int uart_read() { return Serial.available() ? Serial.read() : -1; }
#endif

static uint8_t seq_out = 0, host_seq = 0;
static uint32_t boot_us = 0, tick = 0, next_tick_us = 0, last_valid_tick = 0, latency_us = 0;
static uint16_t watchdog_ticks = 100, stream_every = 0;
static float held_v = 0.0f, applied_v = 0.0f, tach_v = 0.0f, reference = NAN;
static float out_v = 0.0f;  // what the H-bridge applies: held_v in PWM steps of SUPPLY_V/255
static float limit_v = VOLTAGE_LIMIT_V;  // every output within +/-limit_v (SET_LIMIT lowers it)
static uint8_t duty_cap = 0;  // the most PWM steps within limit_v (set in setup())
static float out_v_us = 0.0f;  // integral of out_v since the tick began, V us
static uint32_t out_since_us = 0, tick_start_us = 0;

static void integrate_out(uint32_t now_us) {
  out_v_us += out_v * (float)(now_us - out_since_us);
  out_since_us = now_us;
}
static uint8_t tripped = 0, have_gains = 0, loop_on = 0, overrun = 0;
static MlPid pid;  // the device loop's gains and state; a PI runs pid.pi alone
static MlPi &pi = pid.pi;
static uint8_t run_pid = 0;  // the gains stored last were SET_PID_GAINS
static uint8_t rx[ML_MAX_WIRE];
static uint16_t rx_len = 0;

static void send_frame(uint8_t type, const uint8_t *body, uint8_t len) {
  uint8_t wire[ML_MAX_WIRE];
  seq_out++;
  uint16_t n = ml_frame_encode(ML_PROTOCOL_VERSION, seq_out, host_seq, type, body, len, wire);
  uart_write(wire, n);
}

static void send_ack(uint8_t type, uint8_t seq, uint8_t status) {
  uint8_t body[3] = {type, seq, status};
  send_frame(ML_ACK, body, 3);
}

static uint8_t flags() {
  return (loop_on ? ML_FLAG_LOOP : 0) | (tripped ? ML_FLAG_WATCHDOG : 0) |
         (loop_on && pi.saturated ? ML_FLAG_SATURATED : 0) | (stream_every ? ML_FLAG_STREAM : 0) |
         (overrun ? ML_FLAG_OVERRUN : 0);
}

static void send_sample(uint8_t reply) {
  uint8_t b[ML_SAMPLE_SIZE];
  ml_put_u32(b, tick * TICK_US);
  ml_put_u32(b + 4, tick);
  ml_put_f32(b + 8, held_v);
  ml_put_f32(b + 12, tach_v);
  ml_put_f32(b + 16, reference);
  ml_put_u32(b + 20, latency_us);
  b[24] = flags() | (reply ? ML_FLAG_REPLY : 0);
  ml_put_f32(b + 25, applied_v);
  overrun = 0;  // reported
  TRACE_ON(TRACE_SEND);
  send_frame(ML_SAMPLE, b, sizeof b);
  TRACE_OFF(TRACE_SEND);
}

static void send_identity() {
  uint8_t b[15 + sizeof FIRMWARE_NAME];
  b[0] = ML_PROTOCOL_VERSION;
  ml_put_u32(b + 1, TICK_US);
  ml_put_f32(b + 5, VOLTAGE_LIMIT_V);
  ml_put_f32(b + 9, TACH_GAIN);
  ml_put_u16(b + 13, (uint16_t)(watchdog_ticks * TICK_US / 1000UL));
  ml_put_f32(b + 15, SUPPLY_V / 255.0f);  // the PWM step: the host clamps at a whole step
  memcpy(b + ML_IDENTITY_SIZE, FIRMWARE_NAME, sizeof FIRMWARE_NAME - 1);
  send_frame(ML_IDENTITY, b, ML_IDENTITY_SIZE + sizeof FIRMWARE_NAME - 1);
}

static float clamp_v(float v) {
  if (!(v - v == 0.0f)) return 0.0f;  // NaN or inf: 0 V, as motorloop.limits.clamp_voltage
  return v > limit_v ? limit_v : (v < -limit_v ? -limit_v : v);
}

static void drive(float v) {
  uint8_t duty = ml_pwm_duty(v, SUPPLY_V, duty_cap);  // the nearest step, within the limit
  digitalWrite(PIN_IN1, v >= 0.0f ? HIGH : LOW);
  digitalWrite(PIN_IN2, v >= 0.0f ? LOW : HIGH);
#if defined(__AVR_ATmega328P__)
  // The compare register alone: OC1A stays connected (setup()), and duty 0 holds the pin
  // low. analogWrite() disconnected the pin at 0 and reconnected it before writing the
  // new duty, so after a lower SET_LIMIT the pin first ran the old, larger duty (the
  // simulated pins passed the limit: tests/plant/test_avr_pid.py); on the chip the
  // compare register only follows OCR1A at TOP, so it kept that duty for up to a period.
  OCR1A = duty;
#else
  analogWrite(PIN_PWM, duty);
#endif
  integrate_out(micros());
  out_v = (v >= 0.0f ? 1.0f : -1.0f) * duty * (SUPPLY_V / 255.0f);
}

#ifndef USE_ENCODER
#if defined(__AVR_ATmega328P__)
// The conversion (13 ADC clocks at 125 kHz: 104 us) starts ADC_LEAD_US before the tick
// instead of at it: analogRead() spun the whole conversion inside the tick, 1,900 of
// its 16,000 cycles (measured on the simulated board). The sample is as much older.
#define ADC_LEAD_US 120UL
static uint8_t adc_busy = 0;
static void adc_start() {
  ADMUX = _BV(REFS0) | (PIN_TACH - A0);  // AVcc reference, as analogRead(DEFAULT)
  ADCSRA |= _BV(ADSC);
  adc_busy = 1;
}
static uint16_t adc_result() {
  if (!adc_busy) adc_start();
  while (ADCSRA & _BV(ADSC)) {
  }
  adc_busy = 0;
  return ADC;
}
#else
#define ADC_LEAD_US 0UL
static void adc_start() {}
static uint16_t adc_result() { return analogRead(PIN_TACH); }
#endif
#endif

static float read_tach() {
#ifdef USE_ENCODER
  noInterrupts();
  long count = encoder_count;
  interrupts();
  // Over the time since the last read as it was, not the nominal tick: a tick that
  // starts late (a command being handled) would otherwise read a count short.
  uint32_t now = micros();
  float speed = (count - last_count) * (1e6f / ENCODER_COUNTS_PER_RAD) / (float)(now - last_read_us);
  last_count = count;
  last_read_us = now;
  return TACH_GAIN * speed;  // report as the equivalent tachometer voltage
#else
  // Code c covers [c, c + 1) LSB at the pin (datasheet 24.7): its centre is c + 0.5.
  // Reading c itself put every speed half an LSB low (9.8 mV, 0.49 rad/s on the lab's
  // -0.02 V/(rad/s) tachometer); tests/plant/test_avr_board.py measures the bias.
  return (adc_result() - 511.5f) * (2.0f * TACH_FULL_SCALE / 1024.0f);
#endif
}

/* After SET_GAINS or SET_PID_GAINS stored valid gains (ok) or refused them: which law the
 * loop runs, and the ack. */
static void gains_stored(const MlFrame *f, uint8_t ok, uint8_t is_pid) {
  if (ok) {
    run_pid = is_pid;
    have_gains = 1;
  }
  send_ack(f->type, f->seq, ok ? ML_OK : ML_OUT_OF_RANGE);
}

static void handle(const MlFrame *f, uint32_t now_us) {
  const uint8_t *b = f->body;
  switch (f->type) {
    case ML_IDENTIFY:
      if (f->len != 0) break;
      send_identity();
      return;
    case ML_SET_VOLTAGE: {
      if (f->len != 8) break;
      int32_t reacting_to = ml_get_i32(b + 4);
      loop_on = 0;
      held_v = clamp_v(ml_get_f32(b));
      drive(held_v);
      if (reacting_to >= 0 && (uint32_t)reacting_to <= tick)
        latency_us = now_us - (uint32_t)reacting_to * TICK_US;
      // A host that streams and answers every sample wants no answer back: the 38-byte
      // reply doubled the line and cost the tick its budget at 1 kHz (overruns found
      // on the simulated board; tests/plant/test_avr_timing.py).
      if (reacting_to != ML_NO_REPLY) send_sample(1);
      return;
    }
    case ML_READ:
      if (f->len != 0) break;
      send_sample(1);
      return;
    case ML_STREAM_START: {
      if (f->len != 2) break;
      uint16_t hz = ml_get_u16(b);
      stream_every = hz ? (uint16_t)max(1UL, (1000000UL / TICK_US + hz / 2) / hz) : 0;
      send_ack(f->type, f->seq, ML_OK);
      return;
    }
    case ML_STREAM_STOP:
      if (f->len != 0) break;
      stream_every = 0;
      send_ack(f->type, f->seq, ML_OK);
      return;
    case ML_SET_GAINS: {
      if (f->len != 24) break;
      MlPi g;
      g.kp = ml_get_f32(b); g.c0 = ml_get_f32(b + 4); g.c1 = ml_get_f32(b + 8);
      g.u_min = ml_get_f32(b + 12); g.u_max = ml_get_f32(b + 16); g.kb = ml_get_f32(b + 20);
      uint8_t ok = ml_pi_valid(&g, limit_v);
      if (ok) pi = g;
      gains_stored(f, ok, 0);
      return;
    }
    case ML_SET_PID_GAINS: {
      if (f->len != ML_PID_GAINS_SIZE) break;
      MlPid g;
      g.pi.kp = ml_get_f32(b); g.b = ml_get_f32(b + 4); g.c = ml_get_f32(b + 8);
      g.pi.c0 = ml_get_f32(b + 12); g.pi.c1 = ml_get_f32(b + 16);
      g.ad = ml_get_f32(b + 20); g.bd = ml_get_f32(b + 24);
      g.pi.u_min = ml_get_f32(b + 28); g.pi.u_max = ml_get_f32(b + 32);
      g.pi.kb = ml_get_f32(b + 36);
      uint8_t ok = ml_pid_valid(&g, limit_v);
      if (ok) pid = g;
      gains_stored(f, ok, 1);
      return;
    }
    case ML_LOOP_START:
      if (f->len != 4) break;
      if (!have_gains) { send_ack(f->type, f->seq, ML_NO_GAINS); return; }
      reference = ml_get_f32(b);
      if (run_pid) {
        ml_pid_start(&pid, reference, tach_v * (1.0f / TACH_GAIN), held_v);
        held_v = ml_pid_update(&pid, reference, tach_v * (1.0f / TACH_GAIN));  // = held_v
      } else {
        ml_pi_start(&pi, reference - tach_v * (1.0f / TACH_GAIN), held_v);
        held_v = ml_pi_update(&pi, reference - tach_v * (1.0f / TACH_GAIN));  // bumpless: = held_v
      }
      drive(held_v);
      loop_on = 1;
      send_ack(f->type, f->seq, ML_OK);
      return;
    case ML_LOOP_STOP:
      if (f->len != 0) break;
      loop_on = 0;
      held_v = 0.0f;
      drive(0.0f);
      send_ack(f->type, f->seq, ML_OK);
      return;
    case ML_SET_REFERENCE:
      if (f->len != 4) break;
      reference = ml_get_f32(b);
      send_ack(f->type, f->seq, ML_OK);
      return;
    case ML_SET_WATCHDOG: {
      if (f->len != 2) break;
      uint16_t ms = ml_get_u16(b);
      if (ms < 10 || ms > 5000) { send_ack(f->type, f->seq, ML_OUT_OF_RANGE); return; }
      watchdog_ticks = (uint16_t)(ms * 1000UL / TICK_US);
      send_ack(f->type, f->seq, ML_OK);
      return;
    }
    case ML_SET_LIMIT: {
      if (f->len != 4) break;
      float limit = ml_get_f32(b);
      // Finite, at most the firmware's own limit, and at least one PWM step.
      if (!(limit > 0.0f && limit <= VOLTAGE_LIMIT_V) || ml_pwm_cap(limit, SUPPLY_V) == 0) {
        send_ack(f->type, f->seq, ML_OUT_OF_RANGE);
        return;
      }
      limit_v = limit;
      duty_cap = ml_pwm_cap(limit, SUPPLY_V);
      held_v = clamp_v(held_v);
      // Stored gains narrowed to the new limit (each bound clamped, so the order holds):
      // the loop's anti-windup then works at the limit the pins hold.
      pi.u_min = pi.u_min < -limit ? -limit : (pi.u_min > limit ? limit : pi.u_min);
      pi.u_max = pi.u_max > limit ? limit : (pi.u_max < -limit ? -limit : pi.u_max);
      drive(held_v);
      send_ack(f->type, f->seq, ML_OK);
      return;
    }
    default:
      send_ack(f->type, f->seq, ML_UNKNOWN_TYPE);
      return;
  }
  send_ack(f->type, f->seq, ML_BAD_LENGTH);
}

static void receive() {  // bytes up to the end of one block
  for (int got; (got = uart_read()) >= 0;) {
    uint8_t c = (uint8_t)got;
    if (c != 0) {
      if (rx_len < sizeof rx) rx[rx_len++] = c;
      else rx_len = sizeof rx + 1;  // overflow: drop until the next delimiter
      continue;
    }
    MlFrame f;
    if (rx_len && rx_len <= sizeof rx && ml_frame_parse(rx, rx_len, &f) == ML_PARSE_OK &&
        (f.version == ML_PROTOCOL_VERSION || f.type == ML_IDENTIFY) && f.type < 0x80) {
      host_seq = f.seq;
      last_valid_tick = tick;
      tripped = 0;
      TRACE_ON(TRACE_COMMAND);
      handle(&f, micros() - boot_us);  // device time, us since boot
      TRACE_OFF(TRACE_COMMAND);
    }
    rx_len = 0;
    // One block per pass of loop(): in a flood the UART is never empty, and draining it
    // here kept the tick (sensor, watchdog, PI) from running at all (found on the
    // simulated board, tests/plant/test_avr_protocol.py).
    return;
  }
}

static void on_tick() {
  // Read, check the watchdog, compute, output: the output set here holds until the next
  // tick; applied_v is the one that held over the tick that just ended.
  TRACE_ON(TRACE_TICK);
  // The PWM's voltage, not the command (2 V is 2.0235 V on the 8-bit PWM: a log that
  // said 2 V biased an identified gain by 1.2 %), averaged over the
  // tick: a command that lands mid-tick, and the last tick's own computation time,
  // acted for part of it only. Logging the end value shifted a sweep's phase.
  uint32_t now = micros();
  integrate_out(now);
  applied_v = now != tick_start_us ? out_v_us / (float)(now - tick_start_us) : out_v;
  out_v_us = 0.0f;
  tick_start_us = now;
  tick++;
  TRACE_ON(TRACE_ADC);
  tach_v = read_tach();
  TRACE_OFF(TRACE_ADC);
  if (tick - last_valid_tick >= watchdog_ticks && !tripped) {
    tripped = 1;  // no valid command for watchdog_ms: 0 V from this tick on
    loop_on = 0;
    held_v = 0.0f;
  }
  TRACE_ON(TRACE_PI);
  if (loop_on && run_pid)
    held_v = ml_pid_update(&pid, reference, tach_v * (1.0f / TACH_GAIN));
  else if (loop_on)
    held_v = ml_pi_update(&pi, reference - tach_v * (1.0f / TACH_GAIN));
  // The PID's output too is within its limits, which SET_PID_GAINS and SET_LIMIT hold
  // within limit_v, and drive() caps the duty at the largest step within limit_v.
  drive(held_v);
  TRACE_OFF(TRACE_PI);
  if (stream_every && tick % stream_every == 0) send_sample(0);
  TRACE_OFF(TRACE_TICK);
}

void setup() {
  pinMode(PIN_IN1, OUTPUT);
  pinMode(PIN_IN2, OUTPUT);
  pinMode(PIN_PWM, OUTPUT);
#if defined(__AVR_ATmega328P__)
  DDRC |= 0x3E;  // the trace pins
  // Timer1 (pins 9/10) without prescaler: 31 kHz PWM, far above the armature's
  // electrical pole (R/L = 1000 rad/s) and out of the audible range (default: 490 Hz).
  TCCR1B = (TCCR1B & 0xF8) | 0x01;
  OCR1A = 0;
  TCCR1A |= _BV(COM1A1);  // OC1A on pin 9 from now on (phase-correct 8-bit, init()'s mode)
#endif
  duty_cap = ml_pwm_cap(VOLTAGE_LIMIT_V, SUPPLY_V);
  drive(0.0f);
#ifdef USE_ENCODER
  pinMode(2, INPUT_PULLUP);
  pinMode(3, INPUT_PULLUP);
  encoder_begin();
#endif
  uart_begin(ML_BAUD);
  tach_v = read_tach();
  boot_us = micros();
  out_since_us = tick_start_us = boot_us;
  next_tick_us = boot_us + TICK_US;  // tick k falls at boot_us + k TICK_US
  send_frame(ML_BOOT, (const uint8_t *)FIRMWARE_NAME, sizeof FIRMWARE_NAME - 1);
}

void loop() {
  receive();
#if !defined(USE_ENCODER) && defined(__AVR_ATmega328P__)
  if (!adc_busy && (int32_t)(micros() - (next_tick_us - ADC_LEAD_US)) >= 0) adc_start();
#endif
  int32_t late = (int32_t)(micros() - next_tick_us);
  if (late >= 0) {
    if (late >= (int32_t)TICK_US) {  // a whole tick missed: count it, skip it, report it
      uint32_t missed = (uint32_t)late / TICK_US;
      overrun = 1;
      tick += missed;
      next_tick_us += missed * TICK_US;
    }
    next_tick_us += TICK_US;
    on_tick();
  }
}
