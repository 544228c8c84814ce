# What a shift changes in the world. `kind` selects which of the fields below are read;
# the others are ignored. A shift is applied with an intensity in [0, 1] (see ShiftEvent):
# 0 leaves the world as it is, 1 applies the shift fully, values between interpolate
# (only reward_inversion and cartpole_params are continuous; the image shifts are on or off).

string KIND_REWARD_INVERSION="reward_inversion"
string KIND_ROTATION="rotation"
string KIND_COLOUR_SWAP="colour_swap"
string KIND_GW_SWAP="gw_swap"
string KIND_CARTPOLE_PARAMS="cartpole_params"

# One of the KIND_* values above.
string kind

# rotation: counter-clockwise rotation of the egocentric image, in degrees; a multiple of 90.
int32 rotation_degrees

# cartpole_params: the values the shift moves the parameters to. NaN leaves a parameter as it is.
# Cart mass in kg (default world 1.0).
float64 cart_mass
# Half the pole's length in m (default world 0.5).
float64 pole_half_length
# Force applied by an action in N (default world 10.0); a negative value swaps left and right.
float64 force_mag
