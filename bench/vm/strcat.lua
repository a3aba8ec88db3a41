-- String concatenation: short strings joined with numbers, lines built up and restarted.
local total, lines, line = 0, 0, ""
for i = 1, 1500000 do
  local piece = "id" .. i .. ";"
  line = line .. piece
  if i % 50 == 0 then
    total = total + #line
    lines = lines + 1
    line = ""
  end
end
print(lines, total, #line)
