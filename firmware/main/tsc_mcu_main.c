/* The robot controller on an STM32F407: clocks, drivers, then the robot loop (node + Kobuki
 * driver, firmware/robot) once per SysTick at the node's configured rate. The same loop body
 * as the Linux robot (firmware/main/tsc_robot_linux.c), on bxCAN and USART2 instead of SocketCAN
 * and a tty. Build-time node id: TSC_MCU_NODE_ID (make cross MCU_NODE_ID=n).
 *
 * Start-up: 168 MHz clock, status LEDs, Kobuki UART, CAN; then it listens for two robot
 * heartbeat periods, and if another robot announces this node id it stays off the bus (red
 * LED), as tsc-robot-sil refuses to start. Otherwise the watchdog starts and the loop runs:
 * green LED toggling every half second. A loop step that overruns its period is counted in
 * TSC_DIAG.LoopOverruns.
 *
 * Keys: the provisioned key page (tsc_mcu_keys.h, `make provision`) must hold this node's
 * keys, else the robot does not start (red LED), as tsc-robot-sil refuses to start without
 * --key-file; an image built with MCU_INSECURE=1 (-DTSC_MCU_INSECURE) runs without them and
 * says so in its heartbeat. The authentication seed comes from the RNG. */
#include <stdbool.h>
#include <stdint.h>

#include "port/mcu/tsc_bxcan.h"
#include "port/mcu/tsc_f4_regs.h"
#include "port/mcu/tsc_mcu_clock.h"
#include "port/mcu/tsc_mcu_cpu.h"
#include "port/mcu/tsc_mcu_keys.h"
#include "port/mcu/tsc_mcu_loop_timer.h"
#include "port/mcu/tsc_mcu_watchdog.h"
#include "port/mcu/tsc_usart.h"
#include "robot/tsc_robot.h"
#include "tsc_proto.h"

#ifndef TSC_MCU_NODE_ID
#define TSC_MCU_NODE_ID 1
#endif

typedef char tsc_mcu_node_id_valid[(TSC_MCU_NODE_ID >= 1 && TSC_MCU_NODE_ID <= 127) ? 1 : -1];

#define LED_GREEN 12u  /* PD12 and PD14: the STM32F4DISCOVERY's green and red LEDs */
#define LED_RED 14u
#define WATCHDOG_MS 250u  /* 25 periods of the default 100 Hz loop; above the slowest (100 ms) */
#define BLINK_US 500000u

static tsc_robot_t robot;
static tsc_sec_keys_t keys;
static tsc_bxcan_t can;
static tsc_usart_t base_uart;

static void leds_init(void)
{
    tsc_f4_gpio_t *g = TSC_F4_GPIOD;
    TSC_F4_RCC->AHB1ENR |= TSC_F4_RCC_AHB1ENR_GPIODEN;
    g->MODER = (g->MODER & ~((3u << (2u * LED_GREEN)) | (3u << (2u * LED_RED)))) |
               (TSC_F4_GPIO_MODE_OUTPUT << (2u * LED_GREEN)) | (TSC_F4_GPIO_MODE_OUTPUT << (2u * LED_RED));
}

static void led_set(uint32_t pin, bool on)
{
    TSC_F4_GPIOD->BSRR = on ? (1u << pin) : (1u << (pin + 16u));
}

/* Stops here for good: off the bus, red LED on, no watchdog (it was not started). */
static void halt(void)
{
    led_set(LED_RED, true);
    for (;;) {
        tsc_mcu_wait_for_interrupt();
    }
}

/* Listens for two robot heartbeat periods: another robot's heartbeat with this id means the
 * id is taken. Other frames heard meanwhile are dropped (nothing is running yet). */
static bool node_id_busy(uint32_t period_us)
{
    uint32_t listen_ticks = 2u * TSC_ROBOT_HEARTBEAT_PERIOD_MS * 1000u / period_us;
    for (uint32_t t = 0u; t < listen_ticks; t++) {
        uint64_t now_us;
        (void)tsc_mcu_loop_timer_wait(&now_us);
        tsc_can_frame_t f;
        for (unsigned n = 0u; n < TSC_BXCAN_RX_QUEUE && tsc_bxcan_recv(&can, &f) == 1; n++) {
            if (f.id == TSC_ROBOT_HEARTBEAT_ID + TSC_MCU_NODE_ID && f.flags == 0u) {
                return true;
            }
        }
    }
    return false;
}

int main(void)
{
    if (tsc_mcu_clock_init() < 0) {
        halt();
    }
    leds_init();
    tsc_node_config_t cfg;
    tsc_node_config_default(&cfg, TSC_MCU_NODE_ID);
#ifndef TSC_MCU_INSECURE
    if (tsc_mcu_keys_parse((const uint8_t *)TSC_MCU_KEY_PAGE_ADDR, TSC_MCU_NODE_ID, &keys) != TSC_MCU_KEYS_OK ||
        tsc_mcu_rng_read(cfg.sec_seed, sizeof cfg.sec_seed) != TSC_MCU_KEYS_OK) {
        halt(); /* not provisioned for this node (or no random source): refuse to start */
    }
    cfg.keys = &keys;
#endif
    tsc_robot_base_config_t base_cfg;
    tsc_robot_base_config_default(&base_cfg);
    base_cfg.real_base = true; /* always a Kobuki on USART2: never the ideal-unicycle path */
    if (tsc_robot_init(&robot, &cfg) != TSC_NODE_OK ||
        tsc_robot_set_base(&robot, &base_cfg) != TSC_ROBOT_OK) {
        halt();
    }
    tsc_usart_init(&base_uart);
    /* Not yet synchronised is fine: the controller joins when the bus is idle, and its state
     * is in every TSC_DIAG. Only a controller that ignores us is fatal. */
    if (tsc_bxcan_init(&can, TSC_MCU_NODE_ID) == TSC_BXCAN_EINIT) {
        halt();
    }
    tsc_port_t port = {.can_ctx = &can, .can_recv = tsc_bxcan_recv, .can_send = tsc_bxcan_send,
                       .can_health = tsc_bxcan_health, .base_ctx = &base_uart,
                       .base_read = tsc_usart_read, .base_write = tsc_usart_write,
                       .base_health = tsc_usart_health};
    uint32_t period_us = tsc_node_loop_period_us(&robot.node);
    tsc_mcu_loop_timer_start(period_us);
    if (node_id_busy(period_us)) {
        halt();
    }
    tsc_mcu_watchdog_start(WATCHDOG_MS);
    uint64_t next_blink_us = 0u;
    bool green = false;
    for (;;) {
        uint64_t now_us;
        if (tsc_mcu_loop_timer_wait(&now_us) > 0u) {
            robot.loop_overruns++;
        }
        tsc_robot_step(&robot, &port, now_us);
        tsc_mcu_watchdog_kick();
        tsc_mcu_loop_timer_set_period(tsc_node_loop_period_us(&robot.node));
        if (now_us >= next_blink_us) {
            green = !green;
            led_set(LED_GREEN, green);
            next_blink_us = now_us + BLINK_US;
        }
    }
}
