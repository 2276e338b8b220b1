# Installed later once the client library exists.
