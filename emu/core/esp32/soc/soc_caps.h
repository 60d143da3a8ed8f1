// soc/soc_caps.h - the ESP32's capabilities arduino-esp32's examples test
#pragma once
#define SOC_LEDC_TIMER_BIT_WIDTH 20
#define SOC_LEDC_CHANNEL_NUM 8
#define SOC_LEDC_SUPPORT_HS_MODE 1
#define SOC_UART_NUM 3
#define SOC_UART_HP_NUM 3
#define SOC_GPIO_PIN_COUNT 40
#define SOC_TOUCH_SENSOR_NUM 10
#define SOC_ADC_PERIPH_NUM 2
#define SOC_CPU_CORES_NUM 2
