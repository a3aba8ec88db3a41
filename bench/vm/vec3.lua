-- 3-vector arithmetic: a table per vector, the operators through a metatable.
local Vec = {}
Vec.__index = Vec
local function vec(x, y, z) return setmetatable({x = x, y = y, z = z}, Vec) end
Vec.__add = function(a, b) return vec(a.x + b.x, a.y + b.y, a.z + b.z) end
Vec.__sub = function(a, b) return vec(a.x - b.x, a.y - b.y, a.z - b.z) end
Vec.__mul = function(a, k)
  if type(a) == "number" then a, k = k, a end
  return vec(a.x * k, a.y * k, a.z * k)
end
function Vec:abs() return math.sqrt(self.x * self.x + self.y * self.y + self.z * self.z) end
-- A damped spring pulling a point towards the origin, stepped with Euler.
local p, v = vec(1, 0.5, -0.25), vec(0, 0.1, 0)
local dt, path = 0.0002, 0
for i = 1, 250000 do
  local a = p * -4 - v * 0.3
  v = v + a * dt
  p = p + v * dt
  path = path + (v * dt):abs()
end
local f = function(x) return string.format("%.17g", x) end
print(f(p.x), f(p.y), f(p.z), f(path))
