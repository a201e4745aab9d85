/* shim.c -- host side of "firmware in the loop": runs a firmware ELF in simavr (libsimavr 1.6)
 * and exposes it to Python through ctypes (clover_sim.avr.shim).
 *
 * UART0 goes to a fresh pty (simavr's uart_pty part; its name is reported, the shared
 * /tmp/simavr-uart0 symlink is not used). TWI (I2C) bus events are forwarded to a Python
 * callback (the BNO055 register model). A periodic "tick" callback, called from the simulation
 * thread at cycles it chooses, reads the motor PWM and drives the latch pin and ADC: every pin
 * access happens on the simulation thread. The loop is paced to real time (or any speed > 0;
 * speed <= 0 runs as fast as the host can). Built at setup time with gcc + pkg-config simavr.
 */
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_irq.h"
#include "sim_io.h"
#include "avr_ioport.h"
#include "avr_twi.h"
#include "avr_adc.h"
#include "uart_pty.h"

enum { TWI_START = 0, TWI_WRITE = 1, TWI_READ = 2, TWI_STOP = 3 };

typedef int (*twi_cb_t)(int kind, int byte);            /* ack (0/1) or the byte read */
typedef uint64_t (*tick_cb_t)(uint64_t cycle);          /* returns the next tick cycle */

typedef struct shim_t {
	avr_t *avr;
	uart_pty_t pty;
	avr_irq_t *twi_irq;
	twi_cb_t twi_cb;
	tick_cb_t tick_cb;
	uint8_t twi_selected;
	pthread_t thread;
	volatile int stop, running, state;
	double speed;
	uint64_t next_tick, next_pace;
	struct timespec wall0;
	/* main-loop marker pin: one edge per firmware loop */
	uint64_t loop_last, loop_max, loop_sum, loop_count;
	int loop_port, loop_bit;
} shim_t;

static double now_s(void) {
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static void twi_hook(struct avr_irq_t *irq, uint32_t value, void *param) {
	shim_t *s = (shim_t *)param;
	avr_twi_msg_irq_t v;
	v.u.v = value;
	if (v.u.twi.msg & TWI_COND_STOP) {
		if (s->twi_selected) s->twi_cb(TWI_STOP, 0);
		s->twi_selected = 0;
	}
	if (v.u.twi.msg & TWI_COND_START) {
		s->twi_selected = 0;
		if (s->twi_cb(TWI_START, v.u.twi.addr)) {
			s->twi_selected = v.u.twi.addr;
			avr_raise_irq(s->twi_irq + TWI_IRQ_INPUT,
			              avr_twi_irq_msg(TWI_COND_ACK, s->twi_selected, 1));
		}
	}
	if (s->twi_selected) {
		if (v.u.twi.msg & TWI_COND_WRITE) {
			int ack = s->twi_cb(TWI_WRITE, v.u.twi.data);
			avr_raise_irq(s->twi_irq + TWI_IRQ_INPUT,
			              avr_twi_irq_msg(TWI_COND_ACK, s->twi_selected, ack ? 1 : 0));
		}
		if (v.u.twi.msg & TWI_COND_READ) {
			int data = s->twi_cb(TWI_READ, 0);
			avr_raise_irq(s->twi_irq + TWI_IRQ_INPUT,
			              avr_twi_irq_msg(TWI_COND_READ, s->twi_selected, (uint8_t)data));
		}
	}
}

static void loop_pin_hook(struct avr_irq_t *irq, uint32_t value, void *param) {
	shim_t *s = (shim_t *)param;
	uint64_t c = s->avr->cycle;
	if (s->loop_last) {
		uint64_t d = c - s->loop_last;
		if (d > s->loop_max) s->loop_max = d;
		s->loop_sum += d;
		s->loop_count++;
	}
	s->loop_last = c;
}

static shim_t *shim_new_quiet(const char *elf, const char *mcu, uint32_t freq, twi_cb_t twi_cb,
                              tick_cb_t tick_cb);

/* Load `elf` for `mcu` at `freq` Hz; NULL on failure (message on stderr). */
shim_t *shim_new(const char *elf, const char *mcu, uint32_t freq, twi_cb_t twi_cb,
                 tick_cb_t tick_cb) {
	/* simavr reports on stdout; the CLI's stdout carries only the device path: send it to stderr */
	fflush(stdout);
	int saved_stdout = dup(1);
	dup2(2, 1);
	shim_t *s = shim_new_quiet(elf, mcu, freq, twi_cb, tick_cb);
	fflush(stdout);
	dup2(saved_stdout, 1);
	close(saved_stdout);
	return s;
}

static shim_t *shim_new_quiet(const char *elf, const char *mcu, uint32_t freq, twi_cb_t twi_cb,
                              tick_cb_t tick_cb) {
	elf_firmware_t f;
	memset(&f, 0, sizeof f);
	if (elf_read_firmware(elf, &f) != 0) {
		fprintf(stderr, "shim: cannot read %s\n", elf);
		return NULL;
	}
	if (!f.mmcu[0]) snprintf(f.mmcu, sizeof f.mmcu, "%s", mcu);
	if (!f.frequency) f.frequency = freq;
	avr_t *avr = avr_make_mcu_by_name(f.mmcu);
	if (!avr) {
		fprintf(stderr, "shim: unknown MCU %s\n", f.mmcu);
		return NULL;
	}
	avr_init(avr);
	avr->log = 1;
	avr->avcc = avr->aref = 5000;   /* mV: the ADC's reference (AVcc on the board) */
	avr_load_firmware(avr, &f);
	shim_t *s = calloc(1, sizeof *s);
	s->avr = avr;
	s->twi_cb = twi_cb;
	s->tick_cb = tick_cb;
	s->speed = 1.0;
	s->loop_port = -1;
	uart_pty_init(avr, &s->pty);
	uart_pty_connect(&s->pty, '0');
	static const char *names[2] = {"twi.in", "twi.out"};
	s->twi_irq = avr_alloc_irq(&avr->irq_pool, 0, 2, names);
	avr_irq_register_notify(s->twi_irq + TWI_IRQ_OUTPUT, twi_hook, s);
	avr_connect_irq(s->twi_irq + TWI_IRQ_INPUT,
	                avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT));
	avr_connect_irq(avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT),
	                s->twi_irq + TWI_IRQ_OUTPUT);
	return s;
}

/* The pty slave the PC opens (e.g. /dev/pts/7). */
const char *shim_pty_name(shim_t *s) { return s->pty.port[0].slavename; }

void shim_watch_loop_pin(shim_t *s, char port, int bit) {
	avr_irq_register_notify(avr_io_getirq(s->avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit),
	                        loop_pin_hook, s);
}

void shim_loop_stats(shim_t *s, uint64_t *max_cycles, uint64_t *sum_cycles, uint64_t *count) {
	*max_cycles = s->loop_max;
	*sum_cycles = s->loop_sum;
	*count = s->loop_count;
}

void shim_loop_reset(shim_t *s) { s->loop_max = s->loop_sum = s->loop_count = 0; }

/* ---- calls valid from inside a callback (simulation thread) or before start ---- */
uint64_t shim_cycle(shim_t *s) { return s->avr->cycle; }
uint32_t shim_frequency(shim_t *s) { return s->avr->frequency; }
int shim_read_io(shim_t *s, int addr) { return s->avr->data[addr]; }

void shim_set_pin(shim_t *s, char port, int bit, int level) {
	avr_raise_irq(avr_io_getirq(s->avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit), level ? 1 : 0);
}

void shim_set_adc_mv(shim_t *s, int channel, uint32_t mv) {
	avr_raise_irq(avr_io_getirq(s->avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + channel), mv);
}

static void *run_thread(void *arg) {
	shim_t *s = (shim_t *)arg;
	avr_t *avr = s->avr;
	const uint64_t pace_step = avr->frequency / 2000;   /* check the wall clock every 0.5 ms */
	double wall0 = now_s();
	uint64_t cycle0 = avr->cycle;
	s->next_pace = cycle0 + pace_step;
	while (!s->stop) {
		int st = avr_run(avr);
		if (st == cpu_Done || st == cpu_Crashed) {
			s->state = st;
			break;
		}
		if (avr->cycle >= s->next_tick && s->tick_cb) s->next_tick = s->tick_cb(avr->cycle);
		if (avr->cycle >= s->next_pace) {
			s->next_pace = avr->cycle + pace_step;
			if (s->speed > 0) {
				double target = wall0 + (double)(avr->cycle - cycle0) / avr->frequency / s->speed;
				double ahead = target - now_s();
				if (ahead > 0) {
					struct timespec ts = {(time_t)ahead, (long)((ahead - (time_t)ahead) * 1e9)};
					nanosleep(&ts, NULL);
				}
			}
		}
	}
	s->running = 0;
	return NULL;
}

/* Start the simulation thread; speed = simulated seconds per wall second (<= 0: unpaced). */
int shim_start(shim_t *s, double speed, uint64_t first_tick) {
	s->speed = speed;
	s->next_tick = first_tick;
	s->stop = 0;
	s->running = 1;
	return pthread_create(&s->thread, NULL, run_thread, s);
}

/* Stop and join the simulation thread; returns the cpu state it ended in (0 = stopped by us). */
int shim_stop(shim_t *s) {
	s->stop = 1;
	pthread_join(s->thread, NULL);
	return s->state;
}

int shim_running(shim_t *s) { return s->running; }
