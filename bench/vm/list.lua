-- Lists: built by appending, then read back by index, several rounds.
local count, total = 0, 0
for round = 1, 40 do
  local items, n = {}, 0
  for i = 0, 299999 do
    n = n + 1
    items[n] = (i * round) % 1000
  end
  for i = 1, n do total = total + items[i] end
  count = count + n
end
print(count, total)
