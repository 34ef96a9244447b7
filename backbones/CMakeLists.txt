# backbones: nothing built yet (see the issue that owns this folder).
