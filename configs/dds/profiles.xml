<?xml version="1.0" encoding="UTF-8"?>
<!--
  The DDS profiles every cavla process loads (cavla_bridge calls load_XML_profiles_file before it
  reads any default QoS; Fast DDS ignores a profile that is loaded later). QoS mirrors ROS 2:
  commands are reliable (writers keep the last 50: 2.5 s of repair time at 20 Hz, see
  docs/ARCHITECTURE.md), camera streams best-effort keep-last 5. Transports are set
  in code from BridgeOptions::transport: shared memory with 8 MB segments (a 640x480 RGB image is
  900 KB) and UDPv4 with 4 MB socket buffers.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="cavla_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <!-- A killed peer is forgotten after 3 s; the watchdogs act much sooner on data age. -->
            <leaseDuration>
              <sec>3</sec>
            </leaseDuration>
            <leaseAnnouncement>
              <sec>1</sec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>

    <!-- DDS Security (PKI-DH, signed governance and permissions, AES-GCM) with the files of
         `./scripts/make_dds_certs.sh runs/dds_certs policy controller`, relative to the working
         directory: `--profile cavla_secure_policy` or `cavla_secure_controller` on any verb. -->
    <participant profile_name="cavla_secure_policy">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration>
              <sec>3</sec>
            </leaseDuration>
            <leaseAnnouncement>
              <sec>1</sec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
        <propertiesPolicy>
          <properties>
            <property>
              <name>dds.sec.auth.plugin</name>
              <value>builtin.PKI-DH</value>
            </property>
            <property>
              <name>dds.sec.auth.builtin.PKI-DH.identity_ca</name>
              <value>file://runs/dds_certs/ca_cert.pem</value>
            </property>
            <property>
              <name>dds.sec.auth.builtin.PKI-DH.identity_certificate</name>
              <value>file://runs/dds_certs/policy_cert.pem</value>
            </property>
            <property>
              <name>dds.sec.auth.builtin.PKI-DH.private_key</name>
              <value>file://runs/dds_certs/policy_key.pem</value>
            </property>
            <property>
              <name>dds.sec.access.plugin</name>
              <value>builtin.Access-Permissions</value>
            </property>
            <property>
              <name>dds.sec.access.builtin.Access-Permissions.permissions_ca</name>
              <value>file://runs/dds_certs/ca_cert.pem</value>
            </property>
            <property>
              <name>dds.sec.access.builtin.Access-Permissions.governance</name>
              <value>file://runs/dds_certs/governance.smime</value>
            </property>
            <property>
              <name>dds.sec.access.builtin.Access-Permissions.permissions</name>
              <value>file://runs/dds_certs/policy_permissions.smime</value>
            </property>
            <property>
              <name>dds.sec.crypto.plugin</name>
              <value>builtin.AES-GCM-GMAC</value>
            </property>
          </properties>
        </propertiesPolicy>
      </rtps>
    </participant>
    <participant profile_name="cavla_secure_controller">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration>
              <sec>3</sec>
            </leaseDuration>
            <leaseAnnouncement>
              <sec>1</sec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
        <propertiesPolicy>
          <properties>
            <property>
              <name>dds.sec.auth.plugin</name>
              <value>builtin.PKI-DH</value>
            </property>
            <property>
              <name>dds.sec.auth.builtin.PKI-DH.identity_ca</name>
              <value>file://runs/dds_certs/ca_cert.pem</value>
            </property>
            <property>
              <name>dds.sec.auth.builtin.PKI-DH.identity_certificate</name>
              <value>file://runs/dds_certs/controller_cert.pem</value>
            </property>
            <property>
              <name>dds.sec.auth.builtin.PKI-DH.private_key</name>
              <value>file://runs/dds_certs/controller_key.pem</value>
            </property>
            <property>
              <name>dds.sec.access.plugin</name>
              <value>builtin.Access-Permissions</value>
            </property>
            <property>
              <name>dds.sec.access.builtin.Access-Permissions.permissions_ca</name>
              <value>file://runs/dds_certs/ca_cert.pem</value>
            </property>
            <property>
              <name>dds.sec.access.builtin.Access-Permissions.governance</name>
              <value>file://runs/dds_certs/governance.smime</value>
            </property>
            <property>
              <name>dds.sec.access.builtin.Access-Permissions.permissions</name>
              <value>file://runs/dds_certs/controller_permissions.smime</value>
            </property>
            <property>
              <name>dds.sec.crypto.plugin</name>
              <value>builtin.AES-GCM-GMAC</value>
            </property>
          </properties>
        </propertiesPolicy>
      </rtps>
    </participant>

    <!-- Trajectories and gripper commands: every one must arrive, in order. A keep-last writer
         drops its oldest sample when full, acknowledged or not, so the depth bounds repair time. -->
    <data_writer profile_name="cavla_command_writer">
      <times>  <!-- fast recovery of lost samples: heartbeats every 50 ms -->
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeatPeriod>
      </times>
      <topic>
        <historyQos>
          <kind>KEEP_LAST</kind>
          <depth>50</depth>
        </historyQos>
      </topic>
      <qos>
        <data_sharing>  <!-- off: segments of killed processes would pile up in /dev/shm -->
          <kind>OFF</kind>
        </data_sharing>
        <reliability>
          <kind>RELIABLE</kind>
          <max_blocking_time>
            <sec>0</sec>
            <nanosec>100000000</nanosec>
          </max_blocking_time>
        </reliability>
        <durability>
          <kind>VOLATILE</kind>
        </durability>
      </qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_writer>
    <!-- As deep as the writer: samples that arrive after a lost one wait in the reader's history
         until the repair, and a full keep-last history discards the repaired sample when it comes. -->
    <data_reader profile_name="cavla_command_reader">
      <topic>
        <historyQos>
          <kind>KEEP_LAST</kind>
          <depth>50</depth>
        </historyQos>
      </topic>
      <qos>
        <data_sharing>  <!-- off: segments of killed processes would pile up in /dev/shm -->
          <kind>OFF</kind>
        </data_sharing>
        <reliability>
          <kind>RELIABLE</kind>
        </reliability>
        <durability>
          <kind>VOLATILE</kind>
        </durability>
      </qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_reader>

    <!-- Joint states: reliable (as ros2_control's joint_state_broadcaster), with a 100 ms deadline
         that the policy-side watchdog also checks on data age. -->
    <data_writer profile_name="cavla_state_writer">
      <times>  <!-- fast recovery of lost samples: heartbeats every 50 ms -->
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeatPeriod>
      </times>
      <topic>
        <historyQos>
          <kind>KEEP_LAST</kind>
          <depth>10</depth>
        </historyQos>
      </topic>
      <qos>
        <data_sharing>  <!-- off: segments of killed processes would pile up in /dev/shm -->
          <kind>OFF</kind>
        </data_sharing>
        <reliability>
          <kind>RELIABLE</kind>
        </reliability>
        <deadline>
          <period>
            <sec>0</sec>
            <nanosec>100000000</nanosec>
          </period>
        </deadline>
      </qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_writer>
    <data_reader profile_name="cavla_state_reader">
      <topic>
        <historyQos>
          <kind>KEEP_LAST</kind>
          <depth>10</depth>
        </historyQos>
      </topic>
      <qos>
        <data_sharing>  <!-- off: segments of killed processes would pile up in /dev/shm -->
          <kind>OFF</kind>
        </data_sharing>
        <reliability>
          <kind>RELIABLE</kind>
        </reliability>
        <deadline>
          <period>
            <sec>0</sec>
            <nanosec>100000000</nanosec>
          </period>
        </deadline>
      </qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_reader>

    <!-- Camera images: the newest frame matters, a lost one does not. Large samples are sent
         asynchronously so that fragmentation does not block the writer. -->
    <data_writer profile_name="cavla_sensor_writer">
      <topic>
        <historyQos>
          <kind>KEEP_LAST</kind>
          <depth>5</depth>
        </historyQos>
      </topic>
      <qos>
        <data_sharing>  <!-- off: segments of killed processes would pile up in /dev/shm -->
          <kind>OFF</kind>
        </data_sharing>
        <reliability>
          <kind>BEST_EFFORT</kind>
        </reliability>
        <publishMode>
          <kind>ASYNCHRONOUS</kind>
        </publishMode>
      </qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_writer>
    <data_reader profile_name="cavla_sensor_reader">
      <topic>
        <historyQos>
          <kind>KEEP_LAST</kind>
          <depth>5</depth>
        </historyQos>
      </topic>
      <qos>
        <data_sharing>  <!-- off: segments of killed processes would pile up in /dev/shm -->
          <kind>OFF</kind>
        </data_sharing>
        <reliability>
          <kind>BEST_EFFORT</kind>
        </reliability>
      </qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_reader>
  </profiles>
</dds>
