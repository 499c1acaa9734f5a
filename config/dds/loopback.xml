<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile of hydro-nav (selected by scripts/env.sh): every transport on this
     machine only - UDPv4 on 127.0.0.1 and shared memory. HYDRO_DDS_NETWORK=1 leaves Fast
     DDS's defaults (every interface) for a robot whose nodes span machines. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>hydro_loopback_udp</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>hydro_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="hydro_loopback" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>hydro_loopback_udp</transport_id>
        <transport_id>hydro_shm</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
