// esp_mac.h - the board's MAC addresses (fixed: the rig has no eFuse;
// esp32_api.cpp): station 24:0A:C4:00:00:01, soft-AP +1, Bluetooth +2,
// Ethernet +3, as the ESP32 derives them from its base address.
#pragma once
#include <stdint.h>
#include "esp_timer.h"   // esp_err_t, ESP_OK
typedef enum {
  ESP_MAC_WIFI_STA,
  ESP_MAC_WIFI_SOFTAP,
  ESP_MAC_BT,
  ESP_MAC_ETH,
  ESP_MAC_IEEE802154,
  ESP_MAC_BASE,
  ESP_MAC_EFUSE_FACTORY,
  ESP_MAC_EFUSE_CUSTOM,
  ESP_MAC_EFUSE_EXT,
} esp_mac_type_t;
esp_err_t esp_efuse_mac_get_default(uint8_t* mac);
esp_err_t esp_read_mac(uint8_t* mac, esp_mac_type_t type);
esp_err_t esp_base_mac_addr_get(uint8_t* mac);
