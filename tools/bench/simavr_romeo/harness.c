/*
 * simavr harness for the Romeo BLE firmware benchmark (tools/bench/bench_firmware.py).
 *
 * Runs the real AVR build (firmware/build/romeo_ble/romeo_ble.elf) on
 * libsimavr's ATmega328P at 16 MHz with the same workload the native run
 * gets from the bench script:
 *   - HC-SR04 stand-in: every TRIG (PB0 = D8) HIGH->LOW edge starts a
 *     measurement; ECHO (PB1 = D9) goes HIGH echo_delay_us later and stays
 *     HIGH for echo_us (a retrigger while busy is ignored, as the module does);
 *   - spike line: pulses of spike_width_us on PD2 (D2 = INT0) at spike_hz,
 *     the first at spike_phase_us;
 *   - UART0 output IRQ: every byte the firmware sends is collected;
 *   - PD7 (D7, motor 2 direction): its level changes are counted.
 * Stops when avr->cycle reaches seconds * 16e6 and prints one JSON object
 * (wall time of the avr_run loop, counters, the UART bytes as hex).
 *
 *   harness ELF [--seconds S] [--echo-us US] [--echo-delay-us US]
 *               [--spike-hz HZ] [--spike-width-us US] [--spike-phase-us US]
 *
 * Build (the bench script does it):
 *   gcc -O2 harness.c $(pkg-config --cflags --libs simavr) -lelf -o harness
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include <simavr/sim_io.h>
#include <simavr/sim_irq.h>
#include <simavr/sim_cycle_timers.h>
#include <simavr/avr_ioport.h>
#include <simavr/avr_uart.h>

#define F_CPU_HZ 16000000ULL

static avr_t *avr;
static avr_irq_t *irq_trig, *irq_echo, *irq_spike, *irq_uart_out, *irq_m2_dir;

static double seconds = 10.0;
static uint64_t echo_cycles, echo_delay_cycles, spike_period_cycles, spike_width_cycles, spike_phase_cycles;

static int trig_level = 0;
static uint64_t busy_until = 0;      /* cycle at which the current echo ends */
static unsigned long trig_falls = 0, echoes = 0, ignored_busy = 0, spikes = 0, m2_dir_changes = 0;
static int m2_dir_level = 0;

static uint8_t *uart_buf;
static size_t uart_len = 0, uart_cap = 0;

static double now_s(void) {
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

/* ---------------------------------------------------------------- HC-SR04 */
static avr_cycle_count_t echo_fall(avr_t *a, avr_cycle_count_t when, void *param) {
	(void)a; (void)when; (void)param;
	avr_raise_irq(irq_echo, 0);
	return 0;
}

static avr_cycle_count_t echo_rise(avr_t *a, avr_cycle_count_t when, void *param) {
	(void)when; (void)param;
	avr_raise_irq(irq_echo, 1);
	echoes++;
	avr_cycle_timer_register(a, echo_cycles, echo_fall, NULL);
	return 0;
}

static void on_trig(struct avr_irq_t *irq, uint32_t value, void *param) {
	(void)irq; (void)param;
	int level = value ? 1 : 0;
	if (level == trig_level) return;      /* PORTB writes that leave PB0 unchanged */
	trig_level = level;
	if (level) return;
	trig_falls++;
	if (avr->cycle < busy_until) { ignored_busy++; return; }
	busy_until = avr->cycle + echo_delay_cycles + echo_cycles;
	avr_cycle_timer_register(avr, echo_delay_cycles, echo_rise, NULL);
}

/* motor 2 direction (PD7 = D7): LOW while the drive turns right, so its
 * changes show the INT0 spike ISR and the drive state machine ran */
static void on_m2_dir(struct avr_irq_t *irq, uint32_t value, void *param) {
	(void)irq; (void)param;
	int level = value ? 1 : 0;
	if (level == m2_dir_level) return;
	m2_dir_level = level;
	m2_dir_changes++;
}

/* ------------------------------------------------------------- spike line */
static avr_cycle_count_t spike_fall(avr_t *a, avr_cycle_count_t when, void *param) {
	(void)a; (void)when; (void)param;
	avr_raise_irq(irq_spike, 0);
	return 0;
}

static avr_cycle_count_t spike_rise(avr_t *a, avr_cycle_count_t when, void *param) {
	(void)param;
	avr_raise_irq(irq_spike, 1);
	spikes++;
	avr_cycle_timer_register(a, spike_width_cycles, spike_fall, NULL);
	return when + spike_period_cycles;    /* absolute cycle of the next rise */
}

/* ------------------------------------------------------------------- UART */
static void on_uart_byte(struct avr_irq_t *irq, uint32_t value, void *param) {
	(void)irq; (void)param;
	if (uart_len == uart_cap) {
		uart_cap = uart_cap ? 2 * uart_cap : 4096;
		uart_buf = realloc(uart_buf, uart_cap);
		if (!uart_buf) { fprintf(stderr, "harness: out of memory\n"); exit(2); }
	}
	uart_buf[uart_len++] = (uint8_t)value;
}

static void quiet_logger(avr_t *a, const int level, const char *fmt, va_list ap) {
	if (level <= LOG_ERROR) {
		(void)a;
		vfprintf(stderr, fmt, ap);
	}
}

static double arg_num(int argc, char **argv, int *i) {
	if (*i + 1 >= argc) { fprintf(stderr, "harness: %s needs a value\n", argv[*i]); exit(2); }
	return atof(argv[++*i]);
}

int main(int argc, char **argv) {
	const char *elf = NULL;
	double echo_us = 1500, echo_delay_us = 460, spike_hz = 50, spike_width_us = 50, spike_phase_us = 5000;
	for (int i = 1; i < argc; i++) {
		if (!strcmp(argv[i], "--seconds")) seconds = arg_num(argc, argv, &i);
		else if (!strcmp(argv[i], "--echo-us")) echo_us = arg_num(argc, argv, &i);
		else if (!strcmp(argv[i], "--echo-delay-us")) echo_delay_us = arg_num(argc, argv, &i);
		else if (!strcmp(argv[i], "--spike-hz")) spike_hz = arg_num(argc, argv, &i);
		else if (!strcmp(argv[i], "--spike-width-us")) spike_width_us = arg_num(argc, argv, &i);
		else if (!strcmp(argv[i], "--spike-phase-us")) spike_phase_us = arg_num(argc, argv, &i);
		else if (argv[i][0] == '-') { fprintf(stderr, "harness: unknown option %s\n", argv[i]); return 2; }
		else elf = argv[i];
	}
	if (!elf) { fprintf(stderr, "usage: harness ELF [--seconds S] ...\n"); return 2; }

	double t_init = now_s();
	avr_global_logger_set(quiet_logger);
	elf_firmware_t fw;
	memset(&fw, 0, sizeof(fw));
	if (elf_read_firmware(elf, &fw) != 0) { fprintf(stderr, "harness: cannot read %s\n", elf); return 1; }
	avr = avr_make_mcu_by_name("atmega328p");
	if (!avr) { fprintf(stderr, "harness: simavr has no atmega328p core\n"); return 1; }
	avr_init(avr);
	avr_load_firmware(avr, &fw);
	avr->frequency = (uint32_t)F_CPU_HZ;  /* the ELF carries no .mmcu section */
	avr->log = LOG_ERROR;

	echo_cycles = (uint64_t)(echo_us * 16.0 + 0.5);
	echo_delay_cycles = (uint64_t)(echo_delay_us * 16.0 + 0.5);
	spike_period_cycles = spike_hz > 0 ? (uint64_t)(F_CPU_HZ / spike_hz + 0.5) : 0;
	spike_width_cycles = (uint64_t)(spike_width_us * 16.0 + 0.5);
	spike_phase_cycles = (uint64_t)(spike_phase_us * 16.0 + 0.5);

	/* UART0: no stdio echo, no poll-sleep (it would usleep() in the run loop) */
	uint32_t flags = 0;
	avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
	flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
	avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
	irq_uart_out = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT);
	avr_irq_register_notify(irq_uart_out, on_uart_byte, NULL);

	irq_trig = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 0);   /* PB0 = D8 */
	irq_echo = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 1);   /* PB1 = D9 */
	irq_spike = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 2);  /* PD2 = D2 = INT0 */
	irq_m2_dir = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 7); /* PD7 = D7 = M2 DIR */
	if (!irq_trig || !irq_echo || !irq_spike || !irq_uart_out || !irq_m2_dir) {
		fprintf(stderr, "harness: missing IRQs\n");
		return 1;
	}
	avr_irq_register_notify(irq_trig, on_trig, NULL);
	avr_irq_register_notify(irq_m2_dir, on_m2_dir, NULL);
	avr_raise_irq(irq_echo, 0);
	avr_raise_irq(irq_spike, 0);
	if (spike_period_cycles)
		avr_cycle_timer_register(avr, spike_phase_cycles, spike_rise, NULL);

	uint64_t end = (uint64_t)(seconds * (double)F_CPU_HZ + 0.5);
	double t0 = now_s();
	int state = cpu_Running;
	while (avr->cycle < end) {
		state = avr_run(avr);
		if (state == cpu_Done || state == cpu_Crashed) break;
	}
	double t1 = now_s();

	const char *state_name = state == cpu_Done ? "done" : state == cpu_Crashed ? "crashed" : "running";
	printf("{\"simavr\": true, \"elf\": \"%s\", \"frequency\": %u, \"cycles\": %llu, \"sim_s\": %.9f, "
	       "\"wall_s\": %.6f, \"init_s\": %.6f, \"state\": \"%s\", \"trig_falls\": %lu, \"echoes\": %lu, "
	       "\"ignored_busy\": %lu, \"spikes\": %lu, \"m2_dir_changes\": %lu, \"uart_bytes\": %zu, \"uart_hex\": \"",
	       elf, avr->frequency, (unsigned long long)avr->cycle, (double)avr->cycle / (double)F_CPU_HZ,
	       t1 - t0, t0 - t_init, state_name, trig_falls, echoes, ignored_busy, spikes, m2_dir_changes, uart_len);
	for (size_t i = 0; i < uart_len; i++) printf("%02x", uart_buf[i]);
	printf("\"}\n");
	return state == cpu_Crashed ? 1 : 0;
}
