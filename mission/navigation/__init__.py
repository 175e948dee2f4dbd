"""How the vehicle moves between places: every leg planned and checked against what the camera
has shown (:mod:`mission.navigation.navigator`), on a grid made from the remembered obstacles
and the people seen (:mod:`mission.navigation.grid`)."""
