#!/usr/bin/env bash
# Makes everything DDS Security needs for occ4d, with openssl: an identity CA and a permissions
# CA, one identity (certificate + private key) per participant role, the governance document and
# one permissions document per identity, both S/MIME-signed by the permissions CA, plus Cyclone
# DDS configuration fragments for clients. See docs/OPERATIONS.md ("DDS Security").
#
#   tools/security/make-credentials.sh OUT_DIR [--days N] [--identities "server world-model client ros2"]
#
# Roles (what the permissions allow; everything else is denied):
#   server       subscribes frames and requests, publishes replies, failover heartbeats and the
#                ROS 2 output (rt/occ4d/*: layers, grids, Octomaps; rt/tf, rt/tf_static)
#   world-model  publishes forecast and observation frames (nothing else)
#   client       publishes requests and reads replies in its own partitions (no frames)
#   ros2         a ROS 2 node reading the layers: subscribes rt/occ4d/*, rt/tf, rt/tf_static, plus the
#                topics every ROS 2 node has (ros_discovery_info, rosout, parameter events)
# An identity name that starts with "server", "world-model", "client" or "ros2" gets that role
# (e.g. server-standby, client-planner, ros2-rviz).
set -euo pipefail

usage() { sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'; exit "${1:-0}"; }
[ $# -ge 1 ] || usage 2
case "$1" in -h|--help) usage 0 ;; esac
OUT="$1"; shift
DAYS=3650
IDENTITIES="server world-model client ros2"
while [ $# -gt 0 ]; do
  case "$1" in
    --days) DAYS="$2"; shift 2 ;;
    --identities) IDENTITIES="$2"; shift 2 ;;
    -h|--help) usage 0 ;;
    *) echo "make-credentials: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
command -v openssl >/dev/null || { echo "make-credentials: openssl is not installed (tools/setup-debian.sh installs it)" >&2; exit 1; }
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
cd "$OUT"
ORG="occ4d"
COUNTRY="DE"

# Validity is checked against the clock: start a day back so that slightly skewed peers agree.
NOT_BEFORE="$(date -u -d '-1 day' +%Y-%m-%dT%H:%M:%S)"
NOT_AFTER="$(date -u -d "+${DAYS} days" +%Y-%m-%dT%H:%M:%S)"

make_ca() {  # name
  openssl ecparam -name prime256v1 -genkey -noout -out "$1_ca_key.pem"
  openssl req -x509 -new -key "$1_ca_key.pem" -sha256 -days "$DAYS" -subj "/C=${COUNTRY}/O=${ORG}/CN=occ4d $1 CA" \
    -out "$1_ca.pem" 2>/dev/null
}
[ -f identity_ca.pem ] || make_ca identity
[ -f permissions_ca.pem ] || make_ca permissions

cat > governance.xml <<GOV
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>230</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
        <!-- Every topic: occ4d's own and the ROS 2 output's (rt/occ4d/*, rt/tf*), whose
             readers are ROS 2 nodes with the ros2 role. -->
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>false</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
GOV
openssl smime -sign -text -in governance.xml -out governance.p7s -signer permissions_ca.pem -inkey permissions_ca_key.pem

# An allow rule: publish|subscribe, partition expression, topics... (a rule without a partition
# expression would cover only the default partition).
rule() {
  local kind="$1" partition="$2"; shift 2
  printf '        <%s>\n          <topics>\n' "$kind"
  for t in "$@"; do printf '            <topic>%s</topic>\n' "$t"; done
  printf '          </topics>\n          <partitions><partition>%s</partition></partitions>\n        </%s>\n' \
    "$partition" "$kind"
}

permissions_for() {  # name role subject
  local name="$1" role="$2" subject="$3" rules
  case "$role" in
    server)
      rules="$(rule subscribe '*' occ4d_forecast occ4d_observation 'occ4d_*_request' occ4d_failover_heartbeat)
$(rule publish '*' 'occ4d_*_reply' occ4d_failover_heartbeat occ4d_frame_ack 'rt/occ4d/*' rt/tf rt/tf_static)" ;;
    world-model)
      # It reads the server's verdict on each of its frames (occ4d_frame_ack).
      rules="$(rule publish '*' occ4d_forecast occ4d_observation)
$(rule subscribe '*' occ4d_frame_ack)" ;;
    client)
      rules="$(rule publish '*' 'occ4d_*_request')
$(rule subscribe 'occ4d.client.*' 'occ4d_*_reply')" ;;
    ros2)
      # The ROS 2 output with its TF, and what rmw_cyclonedds makes for every node (its graph,
      # log and parameters).
      rules="$(rule subscribe '*' 'rt/occ4d/*' rt/tf rt/tf_static ros_discovery_info rt/parameter_events)
$(rule publish '*' ros_discovery_info rt/rosout rt/parameter_events)" ;;
  esac
  cat > "permissions_${name}.xml" <<PERM
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="${name}_grant">
      <subject_name>${subject}</subject_name>
      <validity><not_before>${NOT_BEFORE}</not_before><not_after>${NOT_AFTER}</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>230</max></id_range></domains>
${rules}
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
PERM
  openssl smime -sign -text -in "permissions_${name}.xml" -out "permissions_${name}.p7s" \
    -signer permissions_ca.pem -inkey permissions_ca_key.pem
}

for name in $IDENTITIES; do
  case "$name" in
    server*) role=server ;;
    world-model*) role=world-model ;;
    client*) role=client ;;
    ros2*) role=ros2 ;;
    *) echo "make-credentials: identity '$name' must start with server, world-model, client or ros2" >&2; exit 2 ;;
  esac
  openssl ecparam -name prime256v1 -genkey -noout -out "${name}_key.pem"
  openssl req -new -key "${name}_key.pem" -subj "/C=${COUNTRY}/O=${ORG}/CN=${name}" -out "${name}.csr" 2>/dev/null
  openssl x509 -req -in "${name}.csr" -CA identity_ca.pem -CAkey identity_ca_key.pem -CAcreateserial \
    -days "$DAYS" -sha256 -out "${name}.pem" 2>/dev/null
  rm -f "${name}.csr"
  # The subject exactly as the certificate carries it, every field, no spaces.
  permissions_for "$name" "$role" "CN=${name},O=${ORG},C=${COUNTRY}"

  # Server side: the occ4d-server keys. Other programs: a Cyclone configuration fragment to add
  # to CYCLONEDDS_URI (after a network configuration, e.g. cyclonedds-loopback.xml).
  if [ "$role" = server ]; then
    cat > "${name}.yaml" <<YAML
security:
  enabled: true
  identity_ca: ${OUT}/identity_ca.pem
  identity_certificate: ${OUT}/${name}.pem
  private_key: ${OUT}/${name}_key.pem
  permissions_ca: ${OUT}/permissions_ca.pem
  governance: ${OUT}/governance.p7s
  permissions: ${OUT}/permissions_${name}.p7s
YAML
  fi
  cat > "security-${name}.xml" <<XML
<CycloneDDS><Domain id="any"><Security>
  <Authentication>
    <Library path="dds_security_auth" initFunction="init_authentication" finalizeFunction="finalize_authentication"/>
    <IdentityCA>file:${OUT}/identity_ca.pem</IdentityCA>
    <IdentityCertificate>file:${OUT}/${name}.pem</IdentityCertificate>
    <PrivateKey>file:${OUT}/${name}_key.pem</PrivateKey>
  </Authentication>
  <AccessControl>
    <Library path="dds_security_ac" initFunction="init_access_control" finalizeFunction="finalize_access_control"/>
    <PermissionsCA>file:${OUT}/permissions_ca.pem</PermissionsCA>
    <Governance>file:${OUT}/governance.p7s</Governance>
    <Permissions>file:${OUT}/permissions_${name}.p7s</Permissions>
  </AccessControl>
  <Cryptographic>
    <Library path="dds_security_crypto" initFunction="init_crypto" finalizeFunction="finalize_crypto"/>
  </Cryptographic>
</Security></Domain></CycloneDDS>
XML
done

# occ4d's built-in network configuration (loopback), for programs that set CYCLONEDDS_URI.
cat > cyclonedds-loopback.xml <<'XML'
<CycloneDDS><Domain id="any">
  <General>
    <Interfaces><NetworkInterface name="lo"/></Interfaces>
    <AllowMulticast>false</AllowMulticast>
    <MaxMessageSize>65500B</MaxMessageSize>
    <FragmentSize>62000B</FragmentSize>
  </General>
  <Discovery>
    <ParticipantIndex>auto</ParticipantIndex>
    <MaxAutoParticipantIndex>160</MaxAutoParticipantIndex>
    <Peers><Peer address="127.0.0.1"/></Peers>
  </Discovery>
  <Internal><SocketReceiveBufferSize min="default"/></Internal>
</Domain></CycloneDDS>
XML
chmod 600 ./*_key.pem
echo "make-credentials: wrote CAs, identities ($IDENTITIES), governance and permissions to $OUT"
echo "  server:  occ4d-server --config $OUT/server.yaml"
echo "  others:  CYCLONEDDS_URI=file://$OUT/cyclonedds-loopback.xml,file://$OUT/security-<identity>.xml <program>"
