#!/usr/bin/env bash
# Makes what DDS Security needs (PKI-DH authentication, access control, AES-GCM encryption) for
# the bridge's participants, with openssl:
#   - a CA (ECDSA P-256) that signs every identity certificate and the XML documents;
#   - per participant NAME: NAME_key.pem, NAME_cert.pem and NAME_permissions.smime, which allows it
#     to publish and subscribe every topic on domains 0..232 and denies everything else;
#   - governance.smime: authentication required, discovery, liveliness and data encrypted.
#
#   ./scripts/make_dds_certs.sh DIR [NAME ...]      default names: policy controller
#   ./scripts/make_dds_certs.sh --ca-name "Other CA" DIR intruder   a separate CA in another DIR
#
# cavla_bridge reads DIR through SecurityFiles::from_directory(DIR, NAME) (configs/dds/secure.yaml).
set -euo pipefail

ca_name="cavla DDS CA"
if [ "${1:-}" = "--ca-name" ]; then ca_name="$2"; shift 2; fi
case "${1:-}" in -h|--help|"") sed -n '2,12p' "$0"; exit 0 ;; esac
dir="$1"; shift
names=("$@")
[ ${#names[@]} -gt 0 ] || names=(policy controller)
mkdir -p "$dir"
cd "$dir"
days=3650
not_before=$(date -u +%Y-%m-%dT%H:%M:%S -d '-1 day')
not_after=$(date -u +%Y-%m-%dT%H:%M:%S -d "+$days days")

if [ ! -f ca_key.pem ]; then
  openssl ecparam -name prime256v1 -genkey -noout -out ca_key.pem 2>/dev/null
  openssl req -x509 -new -key ca_key.pem -sha256 -days "$days" -subj "/C=XX/O=cavla/CN=$ca_name" \
    -out ca_cert.pem 2>/dev/null
fi

sign() {  # $1 = XML in, $2 = S/MIME out, signed by the CA
  openssl smime -sign -in "$1" -text -out "$2" -signer ca_cert.pem -inkey ca_key.pem 2>/dev/null
}

cat > governance.xml <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>232</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
XML
sign governance.xml governance.smime

for name in "${names[@]}"; do
  openssl ecparam -name prime256v1 -genkey -noout -out "${name}_key.pem" 2>/dev/null
  openssl req -new -key "${name}_key.pem" -subj "/C=XX/O=cavla/CN=$name" -out "${name}.csr" 2>/dev/null
  openssl x509 -req -in "${name}.csr" -CA ca_cert.pem -CAkey ca_key.pem -CAcreateserial -sha256 \
    -days "$days" -out "${name}_cert.pem" 2>/dev/null
  rm -f "${name}.csr"
  cat > "${name}_permissions.xml" <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-Security/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="${name}_grant">
      <subject_name>CN=${name},O=cavla,C=XX</subject_name>
      <validity>
        <not_before>${not_before}</not_before>
        <not_after>${not_after}</not_after>
      </validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>232</max></id_range></domains>
        <publish><topics><topic>*</topic></topics></publish>
        <subscribe><topics><topic>*</topic></topics></subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
XML
  sign "${name}_permissions.xml" "${name}_permissions.smime"
done
echo "make_dds_certs.sh: CA '$ca_name' and ${names[*]} in $dir"
