<!-- Cyclone DDS configuration for occ4d across hosts (docs/OPERATIONS.md "Across hosts").
     Set CYCLONEDDS_URI=file:///path/to/this.xml for occ4d-server and every client; occ4d's
     built-in configuration (loopback only) is then not used. Replace the interface name and the
     peer addresses with your hosts'; with multicast allowed on your network the Peers list can go. -->
<CycloneDDS><Domain id="any">
  <General>
    <Interfaces><NetworkInterface name="eth0"/></Interfaces>
    <AllowMulticast>false</AllowMulticast>
    <MaxMessageSize>65500B</MaxMessageSize>
    <FragmentSize>62000B</FragmentSize>
  </General>
  <Discovery>
    <ParticipantIndex>auto</ParticipantIndex>
    <MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>
    <Peers>
      <Peer address="10.77.0.1"/>
      <Peer address="10.77.0.2"/>
      <Peer address="10.77.0.3"/>
    </Peers>
    <!-- Announce often, so that peers cut off for longer than the lease find each other again
         within a second or two of the link coming back. -->
    <SPDPInterval>1s</SPDPInterval>
  </Discovery>
  <Internal><SocketReceiveBufferSize min="default"/></Internal>
</Domain></CycloneDDS>
